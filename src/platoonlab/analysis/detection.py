"""Detection metrics of the resilient controller's detector against the attacks run
(docs/attacks.md, "Detection metrics").

What an attack *changes in what the controller reads* decides what its flags mean. The
controller declares, per link, the payload fields it reads (``link_fields()``: the
resilient law and Algorithm 1 read positions and the leader's speed; the predictive
detector reads every field). Each attack is classified from the model alone:

- ``"content"``: a falsification of a field the receiver reads (with a non-zero offset,
  ramp or noise), or a replay (the sender's earlier state sent as new), on the links
  from its targets: the delivered values differ from what the honest sender emitted;
- ``"motion"``: a spoofing with a non-zero offset: the target's beacons are truthful, but
  the position, speed and acceleration they carry are those of a hijacked vehicle;
- ``"availability"``: DoS, burst, delay injection: fewer or later beacons, each of them
  true. The controller knows every information age (the seed counters these attacks
  with the age compensation, not with detection): nothing to detect, detection n/a;
- ``"none"``: the attack changes nothing the controller reads (a falsification of a
  field no receiver reads, a zero offset, a start after the run): detection n/a, and
  the run is the nominal one (tests/attacks/test_detection_metrics.py).

A link i <- j is *attacked* from the earliest start of a content or motion attack on j.
Per run and link, from the recorded flags (the recording grid):

- detection: a flag *raised* (not-flagged -> flagged) at or after the attack's start on
  an attacked link; time to detect = that instant minus the start. The start is never
  later than the first changed beacon the receiver gets (the first one generated in the
  window, delivered after its latency and any losses), so the time reported is an upper
  bound of the time from the first change the controller reads;
- false positives: every flag of a link that is not attacked, and flags of attacked
  links raised before the start (one per run and link); a flag standing since before the
  start is not a detection;
- false-alarm runs: runs with at least one false positive;
- ROC over the threshold delta (Algorithm 1's eps in metres; for the predictive
  detector the score): per run and link, the largest eps (attacked links: after the
  start; honest links: over the whole run) against delta. Exact without mitigation;
  the recording period bounds what peaks are seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..attacks.actuator import Spoofing
from ..attacks.channel import Burst, DelayInjection, DenialOfService
from ..attacks.payload import Falsification, Replay
from ..core.history import ACC, FIELDS, POS, SPD
from ..core.model import SimResult

CONTENT, MOTION, AVAILABILITY, NONE = "content", "motion", "availability", "none"
DETECTABLE = (CONTENT, MOTION)


@dataclass
class DetectionRuns:
    """What the summary needs of each run, (B, E) per link: the first flag at all, the first
    flag raised at or after the attack's start, and the largest eps after the start and overall."""

    first_flag: np.ndarray  # [s], NaN if never flagged
    first_flag_after_start: np.ndarray  # [s], NaN if no flag raised after the start
    peak_eps_after_start: np.ndarray  # -inf if the link is honest
    peak_eps: np.ndarray

    def concat(self, other: "DetectionRuns") -> "DetectionRuns":
        return DetectionRuns(*(np.concatenate([a, b]) for a, b in zip(astuple_fields(self), astuple_fields(other))))


def astuple_fields(runs: DetectionRuns) -> tuple:
    return runs.first_flag, runs.first_flag_after_start, runs.peak_eps_after_start, runs.peak_eps


def controller_reads(model) -> np.ndarray:
    """(F, E) the payload fields the controller reads per link (all, if it does not say)."""
    declared = getattr(model.controller, "link_fields", None)
    if declared is None:
        return np.ones((len(FIELDS), model.links.size), bool)
    return np.asarray(declared(), bool)


def attack_effects(model, horizon: float) -> list[dict]:
    """Every attack of ``model``: its type, targets, start, effect and the links (indices)
    whose delivered information it changes in a way the controller reads."""
    links, reads = model.links, controller_reads(model)
    out = []
    for attack in model.attacks:
        kind = type(attack).__name__.lower()
        from_target = np.isin(links.sender, getattr(attack, "targets", ()))
        effect, changed = NONE, np.zeros(links.size, bool)
        if attack.schedule.start > horizon:
            pass  # starts after the run
        elif isinstance(attack, Falsification):
            lies = attack.offset != 0 or attack.ramp != 0 or attack.noise_std > 0
            changed = from_target & reads[FIELDS.index(attack.field)] & lies
        elif isinstance(attack, Replay):
            # The state `lag` earlier: every field differs once the sender moves.
            changed = from_target & reads.any(axis=0) & (attack.lag > 0)
        elif isinstance(attack, Spoofing):
            changed = from_target & reads[[POS, SPD, ACC]].any(axis=0) & (attack.offset != 0)
        elif isinstance(attack, (DenialOfService, Burst, DelayInjection)):
            effect = AVAILABILITY
        if changed.any():
            effect = MOTION if isinstance(attack, Spoofing) else CONTENT
        targets = list(attack.targets) if hasattr(attack, "targets") else "all"
        out.append({"type": "delay-injection" if kind == "delayinjection" else
                    ("dos" if kind == "denialofservice" else kind),
                    "targets": [int(x) for x in targets] if isinstance(targets, list) else targets,
                    "start": float(attack.schedule.start), "effect": effect,
                    "links": np.flatnonzero(changed)})
    return out


def attack_starts(model, horizon: float) -> np.ndarray:
    """(E,) earliest start of a content or motion attack on each link [s] (inf: not attacked)."""
    start = np.full(model.links.size, np.inf)
    for effect in attack_effects(model, horizon):
        if effect["effect"] in DETECTABLE:
            start[effect["links"]] = np.minimum(start[effect["links"]], effect["start"])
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
    raised = flagged.copy()
    raised[1:] &= ~flagged[:-1]  # not flagged at the previous record
    hit = raised & late[:, None, :]
    first_late = np.where(hit.any(axis=0), time[np.argmax(hit, axis=0)], np.nan)
    peak_late = np.where(late[:, None, :], eps, -np.inf).max(axis=0)
    return DetectionRuns(first, first_late, peak_late, eps.max(axis=0))


def detection_metrics(result: SimResult, delta: float, thresholds: np.ndarray | None = None) -> dict | None:
    runs = detection_runs(result)
    if runs is None:
        return None
    horizon = result.time[-1] if result.time.size else 0.0
    return summarize_detection(runs, attack_starts(result.model, horizon), result.model.links, delta, thresholds,
                               attack_effects(result.model, horizon), detector_of(result.model))


def detector_of(model) -> str:
    return getattr(model.controller, "detector", "seed")


def _link_name(links, e) -> str:
    return f"{links.receiver[e]}<-{links.sender[e]}"


def _latency(ttd: np.ndarray) -> dict:
    detected = np.isfinite(ttd)
    return {"detected": int(detected.sum()), "of": int(ttd.size),
            "detection_rate": float(detected.mean()) if ttd.size else None,
            "time_to_detect_mean": float(np.nanmean(ttd)) if detected.any() else None,
            "time_to_detect_max": float(np.nanmax(ttd)) if detected.any() else None}


def false_positives(runs: DetectionRuns, start: np.ndarray) -> np.ndarray:
    """(B, E) flags that are not detections: on a link no attack changed, or before its attack's start."""
    attacked = np.isfinite(start)
    ever = np.isfinite(runs.first_flag)
    early = attacked[None, :] & ever & (runs.first_flag < start[None, :] - 1e-9)
    return (ever & ~attacked[None, :]) | early


def summarize_detection(runs: DetectionRuns, start: np.ndarray, links, delta: float,
                        thresholds: np.ndarray | None = None, effects: list[dict] | None = None,
                        detector: str = "seed") -> dict:
    attacked = np.isfinite(start)
    first = runs.first_flag
    false_pos = false_positives(runs, start)
    out = {"detector": detector, "delta": delta, "runs": int(first.shape[0]),
           "false_positives": int(false_pos.sum()),
           "false_alarm_runs": int(false_pos.any(axis=1).sum()),
           "false_positive_links": sorted({_link_name(links, e) for e in np.flatnonzero(false_pos.any(axis=0))}),
           "attacked_links": {}, "attacks": []}
    ttd_all = runs.first_flag_after_start - start[None, :]  # (B, E), NaN where not detected
    for e in np.flatnonzero(attacked):
        ttd = ttd_all[:, e]
        detected = np.isfinite(ttd)
        out["attacked_links"][_link_name(links, e)] = {
            "attack_start": float(start[e]), "detected_runs": int(detected.sum()),
            "time_to_detect_mean": None if not detected.any() else float(np.nanmean(ttd)),
            "time_to_detect_max": None if not detected.any() else float(np.nanmax(ttd)),
        }
    for effect in effects or []:
        entry = {k: v for k, v in effect.items() if k != "links"}
        entry["links"] = [_link_name(links, e) for e in effect["links"]]
        if effect["effect"] in DETECTABLE:
            ttd = ttd_all[:, effect["links"]]
            entry["detection"] = _latency(ttd.ravel())
            entry["detection"]["runs_all_links_detected"] = int(np.isfinite(ttd).all(axis=1).sum())
        else:
            entry["detection"] = "n/a"
        out["attacks"].append(entry)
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
