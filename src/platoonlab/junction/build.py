"""From a junction scenario to the crossing simulation's inputs (one vehicle set per run)."""

from __future__ import annotations

import numpy as np

from ..control.resilient import DetectionParams
from ..core.errors import InputError
from ..core.rng import RunKey
from ..core.timegrid import TimeGrid
from ..network.beacons import BeaconConfig
from ..network.topology import Links
from ..scenario.build import beacon_network
from .crossing import CrossingVehicle, FiniteTimeGains
from .guard import StaleGuard
from .detection import CrossingDetection
from .geometry import ARMS, TURNS, Junction, Route
from ..scenario.junction import MODELS, JunctionScenario


def junction_of(sc: JunctionScenario) -> Junction:
    g = sc.junction
    return Junction(g.arm_length, g.lane_width, g.ca_size, g.cz_radius, g.vehicle_width)


def gains_of(sc: JunctionScenario) -> FiniteTimeGains:
    c = sc.control
    return FiniteTimeGains(c.alpha, c.exponents, c.k_p, c.k_v, c.k_c, c.crossing_speed, c.margin)


def guard_of(sc: JunctionScenario) -> StaleGuard | None:
    g = sc.control.guard
    return None if g is None else StaleGuard(g.stop_gap, g.share)


def detection_of(sc: JunctionScenario) -> CrossingDetection | None:
    d = sc.detection
    if d is None or not d.enabled:
        return None
    params = DetectionParams(d.delta, d.mitigation, d.sequential, d.readmit_below, d.readmit_after, sc.simulation.dt)
    return CrossingDetection(params, d.engage_after)


def _vehicle(junction: Junction, arm, turn, model, distance, v_des, **overrides) -> CrossingVehicle:
    route = Route(junction, arm, turn)
    base = dict(MODELS.get(model, MODELS["xc90"]))
    base.update({k: v for k, v in overrides.items() if v is not None})
    return CrossingVehicle(route, base["mass"], base["length"], base["a_min"], base["a_max"], base["v_max"],
                           v_des, s0=route.s_in - distance, v0=min(v_des, base["v_max"]),
                           model=model if model in MODELS else "custom")


def vehicles_of(sc: JunctionScenario, junction: Junction, key: RunKey) -> list[CrossingVehicle]:
    if sc.vehicles:
        out = []
        for i, v in enumerate(sc.vehicles):
            if v.distance > junction.arm_length - junction.h + 1e3:
                raise InputError("too far from the junction", field=f"vehicles[{i}].distance")
            if v.model == "custom" and None in (v.mass, v.length, v.a_min, v.a_max, v.v_max):
                raise InputError("a custom vehicle needs mass, length, a_min, a_max and v_max",
                                 field=f"vehicles[{i}].model")
            out.append(_vehicle(junction, v.arm, v.turn, v.model, v.distance, v.v_des, mass=v.mass,
                                length=v.length, a_min=v.a_min, a_max=v.a_max, v_max=v.v_max))
        return out
    a = sc.arrivals
    rng = np.random.Generator(np.random.PCG64(key.sequence("junction/arrivals")))
    arms = rng.integers(0, 4, a.vehicles)
    out = []
    for k, arm in enumerate(ARMS):
        on_arm = np.flatnonzero(arms == k)
        times = np.sort(rng.uniform(0.0, a.spread, on_arm.size))
        for q in range(1, times.size):  # keep one headway between arrivals on an arm
            times[q] = max(times[q], times[q - 1] + a.headway)
        for t_cz in times:
            turn = TURNS[rng.choice(3, p=np.asarray(a.turns) / np.sum(a.turns))]
            model = "fh16" if rng.random() < a.truck_share else ("xc90" if rng.random() < 0.5 else "s90")
            distance = junction.cz_radius + 5.0 + a.v_des * t_cz  # reach the CZ at t_cz
            out.append(_vehicle(junction, arm, turn, model, distance, a.v_des))
    return out


def network_of(sc: JunctionScenario, n: int, base) -> BeaconConfig:
    grid = TimeGrid.build(sc.simulation.dt, sc.simulation.duration, sc.simulation.record_period)
    links = Links.from_adjacency(np.ones((n, n)) - np.eye(n))
    try:
        config = beacon_network(sc.network, links, grid, base)
    except InputError as exc:
        raise exc.located(field="network") from None
    if config.radio is not None and config.radio.level in ("frame", "event"):
        # The medium's stations (and the sidelink's background traffic) stand on one road; the
        # junction's vehicles drive on four (their distances: junction/crossing.route_points).
        raise InputError(f"the junction runs a radio channel at its analytical level only, not "
                         f"\"{config.radio.level}\" (its vehicles are on crossing roads)", field="network.channel.level")
    return config


def run0_of(loaded):
    """(junction, vehicles, network) as run 0 builds them, InputError located in the file."""
    from ..core.rng import run_keys

    sc = loaded.scenario
    try:
        junction = junction_of(sc)
        vehicles = vehicles_of(sc, junction, run_keys(sc.seed, 1)[0])
        return junction, vehicles, network_of(sc, len(vehicles), loaded.base_dir)
    except InputError as exc:
        raise exc.located(source=loaded.source) from None


def check_junction(loaded) -> None:
    """Build what a run would build (vehicles and network of run 0), raising InputError."""
    run0_of(loaded)
