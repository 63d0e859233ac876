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

from dataclasses import dataclass

import numpy as np

from ..attacks.actuator import Spoofing
from ..attacks.payload import Falsification, Replay
from ..core.engine import SimResult

LIAR_ATTACKS = (Falsification, Replay, Spoofing)


@dataclass
class DetectionRuns:
    """What the summary needs of each run, (B, E) per link: the first flag at all, the first
    flag at or after the attack's start, and the largest eps after the start and overall."""

    first_flag: np.ndarray  # [s], NaN if never flagged
    first_flag_after_start: np.ndarray  # [s], NaN if not flagged after the start
    peak_eps_after_start: np.ndarray  # -inf if the link is honest
    peak_eps: np.ndarray

    def concat(self, other: "DetectionRuns") -> "DetectionRuns":
        return DetectionRuns(*(np.concatenate([a, b]) for a, b in zip(astuple_fields(self), astuple_fields(other))))


def astuple_fields(runs: DetectionRuns) -> tuple:
    return runs.first_flag, runs.first_flag_after_start, runs.peak_eps_after_start, runs.peak_eps


def attack_starts(model, horizon: float) -> np.ndarray:
    """(E,) earliest start of a payload or actuator attack on each link's sender [s] (inf: honest)."""
    links = model.links
    start = np.full(links.size, np.inf)
    for attack in (a for a in model.attacks if isinstance(a, LIAR_ATTACKS)):
        if attack.schedule.start > horizon:
            continue  # starts after the run: the link is honest throughout
        for e in np.flatnonzero(np.isin(links.sender, attack.targets)):
            start[e] = min(start[e], attack.schedule.start)
    return start


def detection_runs(result: SimResult) -> DetectionRuns | None:
    """The per-run reductions of one batch of runs (None: the controller does not detect)."""
    records = result.link_records
    if "flagged" not in records:
        return None
    flagged = records["flagged"] > 0.5  # (R, B, E)
    eps = records["epsilon"]
    time = result.time
    start = attack_starts(result.model, time[-1] if time.size else 0.0)
    late = time[:, None] >= start[None, :] - 1e-9  # (R, E)
    ever = flagged.any(axis=0)
    first = np.where(ever, time[np.argmax(flagged, axis=0)], np.nan)
    hit = flagged & late[:, None, :]
    first_late = np.where(hit.any(axis=0), time[np.argmax(hit, axis=0)], np.nan)
    peak_late = np.where(late[:, None, :], eps, -np.inf).max(axis=0)
    return DetectionRuns(first, first_late, peak_late, eps.max(axis=0))


def detection_metrics(result: SimResult, delta: float, thresholds: np.ndarray | None = None) -> dict | None:
    runs = detection_runs(result)
    if runs is None:
        return None
    start = attack_starts(result.model, result.time[-1] if result.time.size else 0.0)
    return summarize_detection(runs, start, result.model.links, delta, thresholds)


def summarize_detection(runs: DetectionRuns, start: np.ndarray, links, delta: float,
                        thresholds: np.ndarray | None = None) -> dict:
    attacked = np.isfinite(start)
    first = runs.first_flag
    ever = np.isfinite(first)
    early = attacked[None, :] & ever & (first < start[None, :] - 1e-9)
    false_pos = (ever & ~attacked[None, :]) | early
    out = {"delta": delta, "runs": int(first.shape[0]),
           "false_positives": int(false_pos.sum()),
           "false_alarm_runs": int(false_pos.any(axis=1).sum()),
           "false_positive_links": sorted({f"{links.receiver[e]}<-{links.sender[e]}"
                                           for e in np.flatnonzero(false_pos.any(axis=0))}),
           "attacked_links": {}}
    for e in np.flatnonzero(attacked):
        ttd = runs.first_flag_after_start[:, e] - start[e]
        detected = np.isfinite(ttd)
        out["attacked_links"][f"{links.receiver[e]}<-{links.sender[e]}"] = {
            "attack_start": float(start[e]), "detected_runs": int(detected.sum()),
            "time_to_detect_mean": None if not detected.any() else float(np.nanmean(ttd)),
            "time_to_detect_max": None if not detected.any() else float(np.nanmax(ttd)),
        }
    if thresholds is None:
        thresholds = np.linspace(0.0, 5.0, 51)
    out["roc"] = _roc(runs, attacked, thresholds)
    return out


def _roc(runs: DetectionRuns, attacked, thresholds) -> dict:
    peak_attacked = runs.peak_eps_after_start[:, attacked]  # (B, E_att)
    peak_honest = runs.peak_eps[:, ~attacked]
    tpr = [float((peak_attacked > d).mean()) if peak_attacked.size else None for d in thresholds]
    fpr = [float((peak_honest > d).mean()) if peak_honest.size else None for d in thresholds]
    return {"delta": [float(d) for d in thresholds], "detection_rate": tpr, "false_alarm_rate": fpr}
