"""Run a junction scenario: one crossing per run (and its uncoordinated baseline), metrics and tables."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from ..core.rng import RunKey
from ..network.outputs import network_metrics
from ..core.timegrid import TimeGrid
from ..scenario.build import attack_models
from ..scenario.load import LoadedScenario
from .build import detection_of, gains_of, guard_of, junction_of, network_of, vehicles_of
from .crossing import CrossingResult, simulate_crossing
from .metrics import aggregate_detection, crossing_metrics, liar_starts, occupancy


@dataclass
class JunctionOutput:
    loaded: LoadedScenario
    results: list[CrossingResult]  # one per run (random arrivals differ between runs)
    baselines: list[CrossingResult | None]
    metrics: dict
    elapsed: float


def execute_junction(loaded: LoadedScenario, progress=None, runs: range | None = None) -> JunctionOutput:
    """Every run's crossing (or those of ``runs``); ``progress(done, total)`` after each run."""
    sc = loaded.scenario
    junction, gains = junction_of(sc), gains_of(sc)
    coordinated = sc.control.type == "virtual-platoon"
    sim = sc.simulation
    every = max(1, int(round(sim.record_period / sim.dt)))
    start = time.perf_counter()
    results, baselines, per_run = [], [], []
    radio = None
    keys = [RunKey(sc.seed, b) for b in (range(sc.runs) if runs is None else runs)]
    for done, key in enumerate(keys, 1):
        vehicles = vehicles_of(sc, junction, key)
        net = network_of(sc, len(vehicles), loaded.base_dir)
        # "all" targets every vehicle here (there is no leader to spare).
        specs = [a.model_copy(update={"targets": list(range(len(vehicles)))})
                 if getattr(a, "targets", None) == "all" else a for a in sc.attacks]
        attacks = attack_models(specs, len(vehicles), grid_of(sc))
        res = simulate_crossing(junction, vehicles, gains, sim.dt, sim.duration, net, [key], coordinated, every,
                                attacks, detection_of(sc), guard_of(sc))
        base = None
        if sc.baseline and coordinated:
            base = simulate_crossing(junction, vehicles, gains, sim.dt, sim.duration, net, [key], False, every,
                                     attacks)
        results.append(res)
        baselines.append(base)
        per_run.append(crossing_metrics(res, base))
        if res.radio is not None:  # beacons delivered / sent over every link of the run (a campaign's pdr)
            per_run[-1]["pdr"] = float(res.radio.run_pdr[0])
            radio = res.radio if radio is None else radio.merge(res.radio)
        if progress is not None:
            progress(done, len(keys))
    metrics = _aggregate(per_run)
    if radio is not None:  # the coordinated crossings' channel (the baseline's beacons steer nothing)
        metrics["network"] = network_metrics(radio, net.radio, results[0].links.receiver, results[0].links.sender)
    return JunctionOutput(loaded, results, baselines, metrics, time.perf_counter() - start)


def grid_of(sc) -> TimeGrid:
    return TimeGrid.build(sc.simulation.dt, sc.simulation.duration, sc.simulation.record_period)


def _aggregate(per_run: list[dict]) -> dict:
    keys = per_run[0].keys()
    out = {"runs": len(per_run), "per_run": per_run}
    summary = {}
    for k in keys:
        values = [r[k] for r in per_run if r.get(k) is not None]
        if k == "detection":
            summary[k] = aggregate_detection(values)
        elif not values:
            summary[k] = None
        elif k in ("conflicts", "conflicts_baseline", "cleared"):
            summary[k] = int(np.sum(values))
        elif k == "min_crossing_gap":
            summary[k] = float(np.min(values))
        else:
            summary[k] = float(np.mean(values))
    out["overall"] = summary
    return out


def _num(x):
    return None if np.isnan(x) else float(x)


def occupancy_rows(res: CrossingResult) -> list[dict]:
    """CA entry and exit of every vehicle of one run, for metrics.json."""
    occ = occupancy(res)[0]
    return [{"vehicle": i, "route": v.route.name, "mass": v.mass, "ca_entry": _num(occ[i, 0]),
             "ca_exit": _num(occ[i, 1])} for i, v in enumerate(res.vehicles)]


def crossing_table(results: list[CrossingResult], first_run: int = 0) -> pa.Table:
    """Tidy long table, one row per (run, time, vehicle): position is the arc length along
    the vehicle's route [m], distance_to_ca the seed's p_i [m], control the applied
    (saturated) acceleration command [m/s^2], rank the virtual-platoon rank (-1: none yet)."""
    cols = {k: [] for k in ("run", "time", "vehicle", "route", "position", "distance_to_ca", "speed", "control",
                            "rank")}
    for b, res in enumerate(results, first_run):
        R, _, n = res.s.shape
        cols["run"].append(np.full(R * n, b, dtype=np.int32))
        cols["time"].append(np.repeat(res.time, n))
        cols["vehicle"].append(np.tile(np.arange(n, dtype=np.int32), R))
        cols["route"].append(np.tile(np.array([v.route.name for v in res.vehicles]), R))
        cols["position"].append(res.s[:, 0].ravel())
        cols["distance_to_ca"].append(res.p[:, 0].ravel())
        cols["speed"].append(res.v[:, 0].ravel())
        cols["control"].append(res.a[:, 0].ravel())
        cols["rank"].append(res.rank[:, 0].ravel().astype(np.int32))
    return pa.table({k: np.concatenate(v) for k, v in cols.items()})


def detection_table(results: list[CrossingResult], first_run: int = 0) -> pa.Table | None:
    """One row per (run, time, link) of the runs' collaborative detection (None if it did not
    run): eps_ij [m] (NaN while not both members), flagged and engaged (0/1), and lie_start,
    the start of a falsification or replay of the sender [s] (inf: honest)."""
    if any(res.epsilon is None for res in results):
        return None
    cols = {k: [] for k in ("run", "time", "receiver", "sender", "epsilon", "flagged", "engaged", "lie_start")}
    for b, res in enumerate(results, first_run):
        R, _, E = res.epsilon.shape
        cols["run"].append(np.full(R * E, b, dtype=np.int32))
        cols["time"].append(np.repeat(res.time, E))
        cols["receiver"].append(np.tile(res.links.receiver.astype(np.int32), R))
        cols["sender"].append(np.tile(res.links.sender.astype(np.int32), R))
        cols["epsilon"].append(res.epsilon[:, 0].ravel())
        cols["flagged"].append(res.flagged[:, 0].ravel().astype(np.int8))
        cols["engaged"].append(res.engaged[:, 0].ravel().astype(np.int8))
        cols["lie_start"].append(np.tile(liar_starts(res), R))
    return pa.table({k: np.concatenate(v) for k, v in cols.items()})


VEHICLE_COLUMNS = ("arm", "turn", "model", "mass", "length", "a_min", "a_max", "v_max", "v_des", "s0", "v0")


def vehicles_table(results: list[CrossingResult], first_run: int = 0) -> pa.Table:
    """One row per (run, vehicle): its route and model, what the plots need to redraw a run."""
    rows = [(b, i, v) for b, res in enumerate(results, first_run) for i, v in enumerate(res.vehicles)]
    table = {"run": np.array([b for b, _, _ in rows], dtype=np.int32),
             "vehicle": np.array([i for _, i, _ in rows], dtype=np.int32)}
    for name in VEHICLE_COLUMNS:
        if name in ("arm", "turn"):
            table[name] = [getattr(v.route, name) for _, _, v in rows]
        elif name == "model":
            table[name] = [v.model for _, _, v in rows]
        else:
            table[name] = np.array([np.nan if getattr(v, name) is None else getattr(v, name) for _, _, v in rows],
                                   dtype=float)
    return pa.table(table)
