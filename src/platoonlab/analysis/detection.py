"""Detection metrics of the collaborative detection (Algorithm 1) against the attacks run.

A link i <- j is *attacked* when j is a target of a payload or actuator attack (the
vehicles whose information is false or whose motion is hijacked); every other link is
honest. From the recorded per-link flags and statistics eps_ij:

- time to detect, per attacked link: first flag at or after the attack's start, minus the
  start (per run; mean, max and the number of runs detected);
- false positives: flags of honest links, and flags of attacked links before the start;
- false-alarm runs: runs with at least one false positive;
- ROC over the threshold delta: per run and link, the largest eps (attacked links: after
  the start; honest links: over the whole run) against delta, giving the detection rate of
  attacked links and the false-alarm rate of honest ones. It is exact for a run without
  mitigation (with it, isolation changes the later eps); the recording period bounds
  what peaks are seen.
"""

from __future__ import annotations

import numpy as np

from ..attacks.actuator import Spoofing
from ..attacks.payload import Falsification, Replay
from ..core.engine import SimResult

LIAR_ATTACKS = (Falsification, Replay, Spoofing)


def detection_metrics(result: SimResult, delta: float, thresholds: np.ndarray | None = None) -> dict | None:
    records = result.link_records
    if "flagged" not in records:
        return None
    model = result.model
    links = model.links
    flagged = records["flagged"] > 0.5  # (R, B, E)
    eps = records["epsilon"]
    time = result.time
    liars = [a for a in model.attacks if isinstance(a, LIAR_ATTACKS)]
    start = np.full(links.size, np.inf)  # earliest start of an attack on each link's sender
    horizon = time[-1] if time.size else 0.0
    for attack in liars:
        if attack.schedule.start > horizon:
            continue  # starts after the run: the link is honest throughout
        for e in np.flatnonzero(np.isin(links.sender, attack.targets)):
            start[e] = min(start[e], attack.schedule.start)
    attacked = np.isfinite(start)
    ever = flagged.any(axis=0)  # (B, E)
    first = np.where(ever, time[np.argmax(flagged, axis=0)], np.nan)
    early = attacked[None, :] & ever & (first < start[None, :] - 1e-9)
    false_pos = (ever & ~attacked[None, :]) | early
    out = {"delta": delta, "runs": int(flagged.shape[1]),
           "false_positives": int(false_pos.sum()),
           "false_alarm_runs": int(false_pos.any(axis=1).sum()),
           "false_positive_links": sorted({f"{links.receiver[e]}<-{links.sender[e]}"
                                           for e in np.flatnonzero(false_pos.any(axis=0))}),
           "attacked_links": {}}
    for e in np.flatnonzero(attacked):
        late = time >= start[e] - 1e-9
        hit = flagged[late][:, :, e]  # (R', B)
        detected = hit.any(axis=0)
        ttd = np.where(detected, time[late][np.argmax(hit, axis=0)] - start[e], np.nan)
        out["attacked_links"][f"{links.receiver[e]}<-{links.sender[e]}"] = {
            "attack_start": float(start[e]), "detected_runs": int(detected.sum()),
            "time_to_detect_mean": None if not detected.any() else float(np.nanmean(ttd)),
            "time_to_detect_max": None if not detected.any() else float(np.nanmax(ttd)),
        }
    if thresholds is None:
        thresholds = np.linspace(0.0, 5.0, 51)
    out["roc"] = _roc(eps, time, start, attacked, thresholds)
    return out


def _roc(eps, time, start, attacked, thresholds) -> dict:
    after = time[:, None] >= start[None, :] - 1e-9  # (R, E)
    peak_attacked = np.where(after[:, None, :], eps, -np.inf).max(axis=0)[:, attacked]  # (B, E_att)
    peak_honest = eps.max(axis=0)[:, ~attacked]
    tpr = [float((peak_attacked > d).mean()) if peak_attacked.size else None for d in thresholds]
    fpr = [float((peak_honest > d).mean()) if peak_honest.size else None for d in thresholds]
    return {"delta": [float(d) for d in thresholds], "detection_rate": tpr, "false_alarm_rate": fpr}
