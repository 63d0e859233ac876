"""Run a platoonlab platoon of PLEXE controllers in real SUMO (the cross-check).

The platoon drives SUMO's CC car-following model on a straight one-lane road: one vehicle
type per vehicle (its lag as ``tauEngine``, u_max / -u_min as accel / decel, minGap 0 so
SUMO's gap is platoonlab's bumper gap), the controllers selected and parametrized through
the CC model's parameters (full-precision text), followers auto-fed with their leader's
and predecessor's data (the undelayed information of platoonlab's prescribed delay 0),
and the leader driven by platoonlab's leader command (the profile's acceleration, or its
speed-tracking law) as a fixed CC acceleration.

SUMO inserts a vehicle departing at t = 0 at the end of its first step without moving
it, so SUMO time (k + 1) dt corresponds to platoonlab step k.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core.model import Model
from .platoon import text, vehicle_ids, write_routes
from .tools import straight_road

CONTROLLER_CODES = {"acc": 1, "cacc": 2, "ploeg": 4, "consensus": 5, "flatbed": 6}
ROAD_OFFSET = 1000.0  # [m] platoonlab's leader position 0 is this lane position in SUMO

# platoonlab parameter -> CC vehicle parameter key (set per vehicle, full precision)
VEHICLE_KEYS = {"spacing": "ccsp", "acc_headway": "ccaht", "xi": "ccxi", "omega_n": "ccon", "c1": "ccc1",
                "ploeg_h": "ccph", "ploeg_kp": "ccpkp", "ploeg_kd": "ccpkd", "flatbed_ka": "ccfka",
                "flatbed_kv": "ccfkv", "flatbed_kp": "ccfkp", "flatbed_h": "ccfh", "flatbed_d": "ccfd"}
# platoonlab parameter -> vType attribute (no per-vehicle key exists for these)
TYPE_ATTRIBUTES = {"cc_kp": "kp", "acc_lambda": "lambda", "cc_accel": "ccAccel", "cc_decel": "ccDecel"}


@dataclass
class SumoTrajectories:
    time: np.ndarray  # (K+1,) platoonlab time [s]
    position: np.ndarray  # (K+1, N) platoonlab coordinates [m]
    speed: np.ndarray
    acceleration: np.ndarray
    stepping_seconds: float = 0.0  # wall time of the stepping loop (with the reads asked for)
    whole_seconds: float = 0.0  # wall time from SUMO's start to its close (network building excluded)


def run_plexe_in_sumo(model: Model, ballistic: bool = False, record: bool = True,
                      fcd: Path | None = None) -> SumoTrajectories:
    """Simulate ``model`` (a PLEXE controller, prescribed delay 0) in SUMO through libsumo
    and return every step's trajectories. The leader gets platoonlab's leader command as
    a fixed CC acceleration each step: the profile's acceleration, or the speed-tracking
    law evaluated on SUMO's leader speed.

    ``record=False`` reads no state back (only step 0; the benchmarks' simulation alone);
    ``fcd`` has SUMO write its FCD output (every vehicle, every step) to that file."""
    import libsumo

    controller = model.controller
    if controller.name not in CONTROLLER_CODES:
        raise ValueError(f"no SUMO counterpart for controller {controller.name!r}")
    veh, grid = model.vehicles, model.grid
    n, dt = veh.n, grid.dt
    params = controller.p
    ids = vehicle_ids(n)
    with tempfile.TemporaryDirectory(prefix="platoonlab-sumo-") as tmp:
        folder = Path(tmp)
        net = straight_road(folder)
        attributes = [{attr: params[name][i] for name, attr in TYPE_ATTRIBUTES.items()} for i in range(n)]
        routes = write_routes(model, folder / "platoon.rou.xml", ["road"], ROAD_OFFSET, attributes)
        options = ["sumo", "-n", str(net), "-r", str(routes), "--step-length", text(dt), "--no-step-log",
                   "--no-warnings", "--duration-log.disable", "--collision.action", "none"]
        if ballistic:
            options += ["--step-method.ballistic", "true"]
        if fcd is not None:
            options += ["--fcd-output", str(fcd)]
        begin = time.perf_counter()
        libsumo.start(options)
        try:
            libsumo.simulationStep()  # insertion: vehicles appear, do not move
            present = set(libsumo.vehicle.getIDList())
            if present != set(ids):
                raise RuntimeError(f"SUMO inserted {sorted(present)} of {ids}")
            _configure(libsumo, ids, controller, params)
            K = grid.n_steps
            out = np.empty((3, K + 1 if record else 1, n))
            _record(libsumo, ids, out, 0)
            consensus = controller.name == "consensus"
            start = time.perf_counter()
            # The leader's command, as platoonlab's engine forms it (acceleration mode: gain 0).
            leader_u = model.leader_accel + model.leader_gain * model.leader_speed
            for k in range(K):
                u0 = leader_u[k] - model.leader_gain * libsumo.vehicle.getSpeed(ids[0])
                libsumo.vehicle.setParameter(ids[0], "carFollowModel.ccfa", f"1:{text(u0)}")
                if consensus:
                    _feed_consensus(libsumo, ids, veh.length)
                libsumo.simulationStep()
                if record:
                    _record(libsumo, ids, out, k + 1)
            stepping = time.perf_counter() - start
        finally:
            libsumo.close()
        whole = time.perf_counter() - begin
    out[0] -= ROAD_OFFSET
    return SumoTrajectories(grid.time[:out.shape[1]], out[0], out[1], out[2], stepping, whole)


def _configure(libsumo, ids, controller, params) -> None:
    set_ = libsumo.vehicle.setParameter
    set_(ids[0], "carFollowModel.ccac", "1")  # any non-driver controller: ccfa overrides it
    code = str(CONTROLLER_CODES[controller.name])
    for i, vid in enumerate(ids[1:], start=1):
        set_(vid, "carFollowModel.ccds", text(params["cc_desired_speed"][i]))
        set_(vid, "carFollowModel.ccca", "1" if params["use_controller_acceleration"][i] else "0")
        for name, key in VEHICLE_KEYS.items():
            set_(vid, f"carFollowModel.{key}", text(params[name][i]))
        if controller.name == "consensus":
            set_(vid, "carFollowModel.ccps", str(len(ids)))
            set_(vid, "carFollowModel.ccvp", str(i))
        set_(vid, "carFollowModel.ccac", code)
        if controller.uses:
            set_(vid, "carFollowModel.ccaf", f"1:{ids[0]}:{ids[i - 1]}")


def _feed_consensus(libsumo, ids, length) -> None:
    """CONSENSUS reads every car's data (its 'ccvd' parameter); SUMO does not auto-feed it.
    Each step every follower gets every car's current state, stamped with now."""
    now = libsumo.simulation.getTime()
    records = []
    for j, vid in enumerate(ids):
        x, y = libsumo.vehicle.getPosition(vid)
        speed = libsumo.vehicle.getSpeed(vid)
        fields = (j, speed, libsumo.vehicle.getAcceleration(vid), x, y, now, length[j], 0.0, speed, 0.0, 90.0)
        records.append(":".join(str(f) if isinstance(f, int) else text(f) for f in fields))
    # Every record, the receiver's own included: SUMO's CONSENSUS reads its own entry's
    # length in d_ij (multiplied by a zero gain for vehicles behind it, but 0 * garbage is
    # NaN when the uninitialized memory happens to hold NaN or inf: a rare, random failure).
    for vid in ids[1:]:
        for record in records:
            libsumo.vehicle.setParameter(vid, "carFollowModel.ccvd", record)


def _record(libsumo, ids, out, row) -> None:
    for i, vid in enumerate(ids):
        out[0, row, i] = libsumo.vehicle.getLanePosition(vid)
        out[1, row, i] = libsumo.vehicle.getSpeed(vid)
        out[2, row, i] = libsumo.vehicle.getAcceleration(vid)
