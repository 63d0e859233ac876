"""A SUMO co-simulated manoeuvre run beside the native loop's (docs/manoeuvres.md, "SUMO co-simulation").

The native side runs the same runs (same keys: the same beacon losses) on SUMO's vehicle
update (:func:`platoonlab.manoeuvres.sumo.sumo_update`), so the laws, the commands and
the longitudinal update are the same on both sides and what differs is SUMO's lateral
motion (a constant lateral speed W / T against platoonlab's quintic, eq. 1):

    max_t |y_SUMO - y_quintic| = W max_s |s - (10 s^3 - 15 s^4 + 6 s^5)| = 0.14675 W     (5)

at s = (1 - sqrt(1 - 4 / sqrt(30))) / 2 = 0.2403 (and 1 - that), from 30 s^2 (1 - s)^2 = 1.
"""

from __future__ import annotations

import numpy as np

from ..core.history import POS, SPD
from .lanes import lane_of, quintic
from .loop import ManoeuvreResult
from .metrics import manoeuvre_metrics
from .sumo import Cosimulated

_S_PEAK = (1.0 - np.sqrt(1.0 - 4.0 / np.sqrt(30.0))) / 2.0
LATERAL_PEAK = float(_S_PEAK - quintic(_S_PEAK))  # eq. (5) / W: 0.14675


def deviations(cosim: Cosimulated, native: ManoeuvreResult) -> dict:
    """The largest differences over every recorded instant, run and vehicle; the lanes;
    each manoeuvre's outcome on both sides; SUMO's own collision check."""
    co = cosim.result
    setup = co.setup
    dr = np.abs(co.states[..., POS] - native.states[..., POS])
    dv = np.abs(co.states[..., SPD] - native.states[..., SPD])
    lanes = lane_of(native.y, setup.road)
    out = {
        "position_max": float(dr.max()), "speed_max": float(dv.max()),
        "lateral_max": float(np.abs(co.y - native.y).max()),
        "lateral_bound": LATERAL_PEAK * setup.road.lane_width,
        # SUMO's own lane index against the native lane of the centre, every recorded instant.
        "lane_mismatches": int((cosim.lanes != lanes).sum()),
        "final_lanes_agree": bool(np.array_equal(cosim.lanes[-1], lanes[-1])),
        "decisions_agree": bool(np.array_equal(co.phase, native.phase) and np.array_equal(co.pred, native.pred)),
        "sumo_collision_runs": cosim.collision_runs,
        "sumo_collisions": sum(len(c) for c in cosim.collisions),
        "manoeuvres": [],
    }
    for m, c, n in zip(setup.manoeuvres, manoeuvre_metrics(co), manoeuvre_metrics(native)):
        both = c["success"] & n["success"]
        out["manoeuvres"].append({
            "type": m.kind, "completed_sumo": int(c["success"].sum()), "completed_native": int(n["success"].sum()),
            "duration_max_difference": float(np.abs(c["duration"][both] - n["duration"][both]).max())
            if both.any() else None})
    return out
