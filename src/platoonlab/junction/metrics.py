"""Safety and efficiency of a crossing: CA occupancy, conflicts, gaps, settling, delay, energy.

Vehicle i occupies the CA while its front has entered (x_i >= 0) and its rear has not left
(x_i - L_i <= inside length). Two conflicting vehicles whose occupancy intervals overlap
are a collision. The entry and exit times are exact between simulation steps (found in the
simulation loop, junction/crossing.py), so conflicts and the minimum crossing gap do not
depend on the recording period. Travel-time delay: the time to clear the CA against the uncoordinated
baseline (each vehicle at its own speed); energy: traction work sum_i M_i int max(0, a v) dt.

Detection (Algorithm 1 on the virtual platoon, junction/detection.py), with the platoon's
definitions (analysis/detection.py) at the recording period's resolution: a link i <- j is
*attacked* when j is a target of a falsification or replay (its beacons lie), from the
attack's start; it is *exposed* when i and j were both members at some recorded instant
after that start (only then can i test j). Time to detect: the first flag at or after the
start, minus the start. Never engaged: exposed, but i never counted j's beacons (a lie
told from before the platoon engaged is withheld, not flagged). False positives: flags of
honest links, and of attacked links before the start.
"""

from __future__ import annotations

import numpy as np

from ..attacks.payload import Falsification, Replay
from .crossing import CrossingResult
from .geometry import conflict_table


def occupancy(res: CrossingResult) -> np.ndarray:
    """(B, N, 2) CA entry and exit times [s] (nan if never): exact between simulation steps
    when the simulation found them (``ca_times``, junction/crossing.py), else (a result
    re-read from the recorded table) the first recorded instant inside, and outside after."""
    if res.ca_times is not None:
        return res.ca_times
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
    if res.flagged is not None:
        out["detection"] = detection_metrics(res)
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


def liar_starts(res: CrossingResult) -> np.ndarray:
    """(E,) the earliest start of a falsification or replay of each link's sender [s] (inf: honest)."""
    start = np.full(res.links.size, np.inf)
    for attack in res.attacks:
        if isinstance(attack, (Falsification, Replay)):
            hit = np.isin(res.links.sender, attack.targets)
            start[hit] = np.minimum(start[hit], attack.schedule.start)
    return start


def detection_metrics(res: CrossingResult) -> dict:
    """Per run b of ``res``: false positives and, per attacked link, time to detect."""
    links, time = res.links, res.time
    flagged = res.flagged  # (R, B, E)
    member = res.rank >= 0
    cleared = res.x - np.array([v.length for v in res.vehicles]) > np.array([v.route.inside for v in res.vehicles])
    member &= ~cleared
    pair = member[:, :, links.receiver] & member[:, :, links.sender]  # (R, B, E)
    start = liar_starts(res)
    attacked = np.isfinite(start)
    ever = flagged.any(axis=0)  # (B, E)
    first = np.where(ever, time[np.argmax(flagged, axis=0)], np.inf)
    false_pos = ever & (~attacked[None, :] | (first < start[None, :] - 1e-9))
    name = [f"{links.receiver[e]}<-{links.sender[e]}" for e in range(links.size)]
    out = {"delta": res.detection.params.delta, "runs": int(flagged.shape[1]),
           "false_positives": int(false_pos.sum()), "false_alarm_runs": int(false_pos.any(axis=1).sum()),
           "false_positive_links": sorted({name[e] for e in np.flatnonzero(false_pos.any(axis=0))}),
           "attacked_links": {}}
    for e in np.flatnonzero(attacked):
        late = time >= start[e] - 1e-9
        exposed = pair[late][:, :, e].any(axis=0)  # (B,)
        if not exposed.any():
            continue
        hit = flagged[late][:, :, e]
        detected = hit.any(axis=0) & exposed
        trusted = (res.engaged[:, :, e] & pair[:, :, e]).any(axis=0)  # i ever counted j's beacons
        ttd = time[late][np.argmax(hit, axis=0)] - start[e]
        out["attacked_links"][name[e]] = {
            "attack_start": float(start[e]), "exposed_runs": int(exposed.sum()), "detected_runs": int(detected.sum()),
            "never_engaged_runs": int((exposed & ~trusted).sum()),
            "time_to_detect_mean": float(ttd[detected].mean()) if detected.any() else None,
            "time_to_detect_max": float(ttd[detected].max()) if detected.any() else None}
    return out


def aggregate_detection(per_run: list[dict]) -> dict:
    """The per-run detection sections of a Monte Carlo (one simulation per run) merged."""
    out = {"delta": per_run[0]["delta"], "runs": sum(d["runs"] for d in per_run),
           "false_positives": sum(d["false_positives"] for d in per_run),
           "false_alarm_runs": sum(d["false_alarm_runs"] for d in per_run),
           "false_positive_links": sorted({k for d in per_run for k in d["false_positive_links"]}),
           "attacked_links": {}}
    for link in sorted({k for d in per_run for k in d["attacked_links"]}):
        rows = [d["attacked_links"][link] for d in per_run if link in d["attacked_links"]]
        means = [(r["time_to_detect_mean"], r["detected_runs"]) for r in rows if r["detected_runs"]]
        detected = sum(n for _, n in means)
        out["attacked_links"][link] = {
            "attack_start": min(r["attack_start"] for r in rows),
            "exposed_runs": sum(r["exposed_runs"] for r in rows), "detected_runs": detected,
            "never_engaged_runs": sum(r["never_engaged_runs"] for r in rows),
            "time_to_detect_mean": sum(m * n for m, n in means) / detected if detected else None,
            "time_to_detect_max": max((r["time_to_detect_max"] for r in rows if r["detected_runs"]), default=None)}
    return out
