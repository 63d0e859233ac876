"""Metrics per manoeuvre and run (docs/manoeuvres.md, "Metrics per manoeuvre")."""

from __future__ import annotations

import numpy as np

from ..core.history import ACC, POS
from .loop import ManoeuvreResult


def manoeuvre_metrics(result: ManoeuvreResult, band: float = 0.1) -> list[dict[str, np.ndarray]]:
    """One dict per manoeuvre of (B,) arrays: success, duration [s], messages, min_gap [m],
    peak_decel [m/s^2], peak_jerk [m/s^3] (of the manoeuvring vehicle), others_spacing_error
    [m] (largest |gap - s| of the members whose predecessor never changed, from the
    manoeuvre's start to the run's end: the gap closing or opening that follows the
    protocol's end included), settle_time [s] (from the start to the last recorded
    instant at which a CACC member, the manoeuvring vehicle and the re-linked follower
    included, is more than ``band`` from its spacing; nan if that is the run's last)."""
    setup = result.setup
    dt, every = setup.dt, setup.record_every
    rec_dt = dt * every
    steps = np.arange(result.time.size) * every
    out = []
    for q, m in enumerate(setup.manoeuvres):
        start = int(round(m.at / dt))
        done = result.done[:, q]
        success = done >= 0
        accel = result.states[:, :, m.vehicle, ACC]
        jerk = np.abs(np.diff(accel, axis=0)) / rec_dt
        pred = result.pred
        r = result.states[..., POS]
        safe_pred = np.maximum(pred, 0)
        ahead = np.take_along_axis(r, safe_pred, axis=2)
        gap = ahead - setup.length[safe_pred] - r
        steady = np.all(pred == pred[:1], axis=0) & (pred[0] >= 0)  # (B, N)
        steady[:, m.vehicle] = False
        after = steps >= start  # (R,)
        off = np.abs(gap - setup.laws.spacing)
        error = np.where(steady[None] & after[:, None, None], off, 0.0)
        # Members by their own formation (pred >= 0) that are not on their way out.
        unsettled = np.any((pred >= 0) & (off > band), axis=2) & after[:, None]  # (R, B)
        last = np.where(unsettled.any(axis=0), unsettled.shape[0] - 1 - np.argmax(unsettled[::-1], axis=0), -1)
        settled_at = steps[np.clip(last + 1, 0, steps.size - 1)]
        settle = np.where(last < steps.size - 1, np.maximum(settled_at - start, 0) * dt, np.nan)
        out.append({
            "success": success,
            "duration": np.where(success, (done - start) * dt, np.nan),
            "messages": result.sent[:, m.vehicle] + (result.sent[:, m.leader] if m.leader != m.vehicle else 0),
            "min_gap": result.min_gap.copy(),
            "collisions": result.collisions.copy(),
            "peak_decel": np.maximum(-accel.min(axis=0), 0.0),
            "peak_jerk": jerk.max(axis=0),
            "others_spacing_error": error.max(axis=(0, 2)),
            "settle_time": settle,
        })
    return out
