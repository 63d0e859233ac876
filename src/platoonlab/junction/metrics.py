"""Safety and efficiency of a crossing: CA occupancy, conflicts, gaps, settling, delay, energy.

Vehicle i occupies the CA while its front has entered (x_i >= 0) and its rear has not left
(x_i - L_i <= inside length). Two conflicting vehicles whose occupancy intervals overlap
are a collision. Travel-time delay: the time to clear the CA against the uncoordinated
baseline (each vehicle at its own speed); energy: traction work sum_i M_i int max(0, a v) dt.
"""

from __future__ import annotations

import numpy as np

from .crossing import CrossingResult
from .geometry import conflict_table


def occupancy(res: CrossingResult) -> np.ndarray:
    """(B, N, 2) CA entry and exit times [s] (nan if never)."""
    x = res.x
    length = np.array([v.length for v in res.vehicles])
    inside = np.array([v.route.inside for v in res.vehicles])
    t = res.time
    entered = x >= 0
    cleared = x - length > inside
    first_in = np.where(entered.any(axis=0), t[np.argmax(entered, axis=0)], np.nan)
    first_out = np.where(cleared.any(axis=0), t[np.argmax(cleared, axis=0)], np.nan)
    return np.stack([first_in, first_out], axis=-1)


def crossing_metrics(res: CrossingResult, baseline: CrossingResult | None = None, settle_tol: float = 0.5) -> dict:
    occ = occupancy(res)
    table = conflict_table([v.route for v in res.vehicles])
    n = len(res.vehicles)
    conflicts = 0
    gaps = []
    for b in range(occ.shape[0]):
        for i in range(n):
            for k in range(i + 1, n):
                a, c = occ[b, i], occ[b, k]
                if np.isnan(a).any() or np.isnan(c).any():
                    continue
                if table[i, k] and a[0] < c[1] and c[0] < a[1]:
                    conflicts += 1
        order = np.argsort(occ[b, :, 0])
        entry, exit_ = occ[b, order, 0], occ[b, order, 1]
        ok = ~np.isnan(entry)
        entry, exit_ = entry[ok], exit_[ok]
        gaps += list(entry[1:] - exit_[:-1])
    out = {"conflicts": conflicts, "min_crossing_gap": float(np.min(gaps)) if gaps else None,
           "cleared": int(np.sum(~np.isnan(occ[..., 1])))}
    mass = np.array([v.mass for v in res.vehicles])
    dt = np.diff(res.time).mean() if res.time.size > 1 else 0.0
    out["energy"] = float(np.mean(np.sum(mass * np.maximum(res.a * res.v, 0.0), axis=0).sum(axis=-1) * dt))
    if res.coordinated:
        out["settled_before_first_entry"] = _settled(res, occ, settle_tol)
    if baseline is not None:
        base = occupancy(baseline)
        delay = occ[..., 1] - base[..., 1]
        out["mean_delay"] = float(np.nanmean(delay)) if np.isfinite(delay).any() else None
        out["energy_baseline"] = crossing_metrics(baseline)["energy"]
        out["conflicts_baseline"] = crossing_metrics(baseline)["conflicts"]
    return out


def _settled(res: CrossingResult, occ: np.ndarray, tol: float) -> float | None:
    """Fraction of runs where, when the first vehicle entered the CA, every member was
    within ``tol`` of its slot spacing from the member ahead."""
    x, rank = res.x, res.rank
    ok = []
    for b in range(x.shape[1]):
        if np.isnan(occ[b, :, 0]).all():
            continue  # nobody entered the CA in this run: nothing to be settled for
        t_first = np.nanmin(occ[b, :, 0])
        k = np.searchsorted(res.time, t_first)
        members = np.flatnonzero(rank[k, b] >= 0)
        order = members[np.argsort(rank[k, b, members])]
        if order.size < 2:
            ok.append(True)
            continue
        spacing = -np.diff(x[k, b, order])
        length = np.array([v.length for v in res.vehicles])
        inside = np.array([v.route.inside for v in res.vehicles])
        needed = inside[order[:-1]] + length[order[:-1]]
        ok.append(bool(np.all(spacing >= needed - tol)))
    return float(np.mean(ok)) if ok else None
