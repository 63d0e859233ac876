"""SUMO co-simulation of a manoeuvre run: platoonlab decides, SUMO moves the vehicles
(docs/manoeuvres.md, "SUMO co-simulation").

platoonlab's supervisors, beacons, messages and laws run as in the native loop; SUMO 1.28
(libsumo) moves every vehicle on a generated straight road with the scenario's lanes and
lane width: along the road by its CC car-following model, fed platoonlab's command as a
fixed acceleration (its own command path and engine lag, as the platoon kind's
co-simulation, adapters/sumo/cosim.py), across it by its lane-change model, told to obey:
lane-change mode 0 (no change of its own; a TraCI request executed without SUMO's own
safety check: platoonlab's eq. (4) already checked it) and ``changeLane`` at the step the
loop's lane change starts, over ``--lanechange.duration`` = the road's change_duration
(SUMO's continuous lane change: a constant lateral speed W / T). The lateral positions
the loop reads (radar, overlap, the target lane's check, collisions) are SUMO's. The loop
is the compiled tick, stepped one step at a time: SUMO's position, speed and acceleration
replace the tick's in the history slot of the next step. SUMO's own collision check runs
too (``--collision.action warn``, contact at a gap below 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..adapters.sumo.cosim import ROAD_OFFSET, start_recorded
from ..adapters.sumo.platoon import text, vehicle_ids, write_vehicles
from ..adapters.sumo.tools import ROAD_LENGTH, straight_road
from ..core.rng import RunKey
from ..vehicles.dynamics import PlexeEuler
from .lanes import MOVING
from .loop import ManoeuvreResult, simulate
from .setup import Setup


def sumo_update(setup: Setup) -> PlexeEuler:
    """SUMO's CC vehicle update (docs/plexe.md) for the native loop: the reference a
    co-simulated run is compared with (the same command path, engine and Euler step)."""
    return PlexeEuler(setup.lag, setup.dt, setup.u_min, setup.u_max)


def road_length(setup: Setup, offset: float) -> float:
    """A road no vehicle reaches the end of [m]: the front-most start, then the whole run at
    the fastest speed any law here aims for (a joiner's approach is the fastest) + 20 m/s."""
    top = float(max(setup.speed.max(), setup.cruise.max(), setup.leader_speed.max()))
    return max(ROAD_LENGTH, offset + float(setup.position.max()) + setup.duration * (
        top + setup.laws.approach_extra_speed + 20.0) + 1000.0)


@dataclass(frozen=True)
class SumoCollision:
    step: int  # platoonlab step whose state SUMO found in contact
    collider: int
    victim: int
    kind: str  # SUMO's collision type (collision, frontal, side, ...)


class SumoLanes:
    """A plant for :func:`platoonlab.manoeuvres.loop.simulate` (one run, a ``loop.Mover``):
    SUMO moves the vehicles along the road (``step``) and across it (``steer``, ``y``)."""

    def __init__(self, setup: Setup, folder: Path, depart_offset: float | None = None):
        import libsumo

        self.ls = libsumo
        self.setup = setup
        road, n = setup.road, setup.n
        folder.mkdir(parents=True, exist_ok=True)
        # Lane position of platoon 0's leader at t = 0: everyone behind it on the road.
        self.offset = ROAD_OFFSET - min(0.0, float(setup.position.min())) if depart_offset is None else depart_offset
        net = straight_road(folder, length=road_length(setup, self.offset), lanes=road.lanes,
                            lane_width=road.lane_width)
        width = [{"width": road.vehicle_width}] * n  # SUMO's lateral contact = platoonlab's overlap
        routes = write_vehicles(folder / "platoon.rou.xml", ["road"], self.offset, setup.lag, setup.u_min, setup.u_max,
                                setup.length, setup.position, setup.speed, width, lane=setup.lane, lanes=road.lanes)
        self.ids = vehicle_ids(n)
        start_recorded(libsumo, folder, net, routes, setup.dt, False, self.ids,
                       {"collision.action": "warn", "collision.mingap-factor": "0",
                        "lanechange.duration": text(road.change_duration)})
        for vid in self.ids:
            libsumo.vehicle.setParameter(vid, "carFollowModel.ccac", "1")  # a CC controller: ccfa applies
            libsumo.vehicle.setLaneChangeMode(vid, 0)  # no change of its own; requests obeyed unchecked
        self.y_lane0 = libsumo.lane.getShape("road_0")[0][1]  # platoonlab's y = 0: lane 0's centre
        # The command path the tick applies and records: SUMO's, which SUMO itself applies
        # to the raw commands it is fed (the same numbers).
        self.integrator = sumo_update(setup)
        self.asked = np.asarray(setup.lane, np.int64).copy()  # the lane each vehicle was last told to take
        self.hold = setup.duration + 1.0  # [s] how long SUMO keeps a vehicle in the lane it was told
        self.lanes = np.empty((setup.n_steps + 1, n), np.int64)  # SUMO's lane index per step
        self.collisions: list[SumoCollision] = []
        self._touching: set[tuple[int, int]] = set()
        self._k = 0
        self._read()

    def _read(self) -> None:
        ls, n = self.ls, self.setup.n
        self.state = np.empty((n, 3))
        self.y = np.empty(n)
        for i, vid in enumerate(self.ids):
            self.state[i] = ls.vehicle.getLanePosition(vid) - self.offset, ls.vehicle.getSpeed(vid), \
                ls.vehicle.getAcceleration(vid)
            self.y[i] = ls.vehicle.getPosition(vid)[1] - self.y_lane0
            self.lanes[self._k, i] = ls.vehicle.getLaneIndex(vid)

    def steer(self, change: np.ndarray, target: np.ndarray) -> None:
        """The lane changes the loop started this step, asked of SUMO."""
        for i in np.flatnonzero((change == MOVING) & (target != self.asked)):
            self.ls.vehicle.changeLane(self.ids[i], int(target[i]), self.hold)
            self.asked[i] = target[i]

    def step(self, u: np.ndarray) -> np.ndarray:
        """SUMO's step under the laws' commands u (N,), each a fixed acceleration (ccfa)
        that SUMO takes through its own command path; the next (N, 3) r, v, a."""
        ls = self.ls
        for i, vid in enumerate(self.ids):
            ls.vehicle.setParameter(vid, "carFollowModel.ccfa", f"1:{text(u[i])}")
        ls.simulationStep()
        self._k += 1
        self._read()
        kinds = {(int(c.collider[1:]), int(c.victim[1:])): c.type for c in ls.simulation.getCollisions()}
        self.collisions += [SumoCollision(self._k, a, b, kinds[a, b]) for a, b in sorted(set(kinds) - self._touching)]
        self._touching = set(kinds)
        return self.state.copy()

    def close(self) -> None:
        self.ls.close()


@dataclass
class Cosimulated:
    """Runs co-simulated with SUMO, stacked along the run axis."""

    result: ManoeuvreResult  # what the loop recorded: SUMO's motion, platoonlab's decisions
    lanes: np.ndarray  # (R, B, N) SUMO's lane index at the recorded instants
    collisions: list[list[SumoCollision]] = field(default_factory=list)  # per run, SUMO's contact onsets

    @property
    def collision_runs(self) -> int:
        return sum(1 for c in self.collisions if c)


def cosimulate(setup: Setup, keys: list[RunKey], folder: Path, depart_offset: float | None = None) -> Cosimulated:
    """One SUMO instance per run, one after the other (SUMO's files under ``folder/run<b>``)."""
    return joined([cosimulate_one(setup, key, folder, depart_offset) for key in keys])


def cosimulate_one(setup: Setup, key: RunKey, folder: Path, depart_offset: float | None = None) -> Cosimulated:
    plant = SumoLanes(setup, folder / f"run{key.index}", depart_offset)
    try:
        result = simulate(setup, [key], plant=plant)
    finally:
        plant.close()
    return Cosimulated(result, plant.lanes[::setup.record_every][:, None], [plant.collisions])


def joined(runs: list[Cosimulated]) -> Cosimulated:
    return Cosimulated(stack([c.result for c in runs]), np.concatenate([c.lanes for c in runs], axis=1),
                       [events for c in runs for events in c.collisions])


def stack(results: list[ManoeuvreResult]) -> ManoeuvreResult:
    """Single runs as one result: recorded (R, B, N) arrays along axis 1, per-run ones along axis 0."""
    out = {}
    for f in fields(ManoeuvreResult):
        values = [getattr(r, f.name) for r in results]
        if f.name in ("time", "setup") or values[0] is None:
            out[f.name] = values[0]
        else:  # (R, B, N[, 4]) recorded; (B,), (B, Q), (B, N) per run
            out[f.name] = np.concatenate(values, axis=1 if values[0].ndim >= 3 else 0)
    return ManoeuvreResult(**out)
