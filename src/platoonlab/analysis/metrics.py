"""Performance and safety metrics of a simulated platoon.

Per follower i and run b, over the recorded instants (spacing error e_i = gap_i - s_i):

- spacing_error_rms, spacing_error_max: RMS and max of |e_i| [m]
- settling_time: the first instant after which |e_i| stays within the band [s]
  (None when it is outside the band at the end)
- min_gap: smallest bumper-to-bumper gap over *every* simulation step [m]
- collisions: collision onsets (gap <= 0) detected over every step
- max_abs_jerk: max |a_i'| with a_i' = (u_i - a_i)/T_i + w_i, the model's jerk [m/s^3]
- speed_error_rms: RMS of v_i - v_0 [m/s]
- string_amplification: ||e_i||_inf / ||e_{i-1}||_inf for i >= 2 [-], the sup norm over the
  recorded instants of one run, defined only where the predecessor's ||e_{i-1}||_inf is at
  least ``floor`` (default 1 cm, docs/model.md "String amplification"): a ratio of errors
  below it is a ratio of numerical and transient residue, not a measure of a disturbance
  propagating, so it is None ("n/a"). A ratio > 1 thus always compares two errors above the
  floor. The platoon-wide value is the largest ratio (> 1 means errors grow along the platoon)

Aggregation: a vehicle's entry is the worst value over runs; "overall" is the worst over
vehicles (max, or min for min_gap; collisions are summed).
"""

from __future__ import annotations

import numpy as np

from ..core.model import SimResult
from .detection import (attack_effects, attack_starts, detection_runs, detector_of, false_positives,
                        summarize_detection)

WORST_IS_MIN = {"min_gap"}
#: Smallest predecessor peak spacing error [m] a string amplification ratio is computed from
#: (docs/model.md, "String amplification"): 1 cm, an order below automotive radar range
#: accuracy (~0.1 m), and far above the integrator's rounding (~1e-12 m).
STRING_AMPLIFICATION_FLOOR = 0.01
METRICS = ("spacing_error_rms", "spacing_error_max", "settling_time", "min_gap", "collisions",
           "max_abs_jerk", "speed_error_rms", "string_amplification")


def per_run_vehicle(result: SimResult, band: float,
                    floor: float = STRING_AMPLIFICATION_FLOOR) -> dict[str, np.ndarray]:
    """Each metric as a (B, N-1) array over runs and followers (NaN where undefined).

    ``floor`` [m]: string amplification only where the predecessor's peak error reaches it."""
    model = result.model
    e = result.spacing_error  # (R, B, N-1)
    abs_e = np.abs(e)
    out: dict[str, np.ndarray] = {}
    out["spacing_error_rms"] = np.sqrt(np.mean(e * e, axis=0))
    out["spacing_error_max"] = abs_e.max(axis=0)
    outside = abs_e > band
    any_outside = outside.any(axis=0)
    last_out = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)  # last recorded index outside
    settle_idx = np.where(any_outside, last_out + 1, 0)
    settled = settle_idx < outside.shape[0]
    out["settling_time"] = np.where(settled, result.time[np.minimum(settle_idx, outside.shape[0] - 1)], np.nan)
    out["min_gap"] = result.min_gap
    collisions = np.zeros(result.min_gap.shape)
    for ev in result.collisions:
        collisions[ev.run, ev.vehicle - 1] += 1
    out["collisions"] = collisions
    rec_k = np.minimum(np.round(result.time / model.grid.dt).astype(int), model.grid.n_steps)
    w = model.disturbance[rec_k][:, None, :]  # (R, 1, N)
    jerk = (result.control - result.acceleration) / model.vehicles.lag + w
    out["max_abs_jerk"] = np.abs(jerk[:, :, 1:]).max(axis=0)
    dv = result.speed[:, :, 1:] - result.speed[:, :, :1]
    out["speed_error_rms"] = np.sqrt(np.mean(dv * dv, axis=0))
    peak = out["spacing_error_max"]
    ratio = np.full(peak.shape, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio[:, 1:] = np.where(peak[:, :-1] >= floor, peak[:, 1:] / peak[:, :-1], np.nan)
    out["string_amplification"] = ratio
    return out


def _worst(name: str, values: np.ndarray, axis):
    if name == "collisions":
        return np.sum(values, axis=axis)
    if name == "settling_time":
        # Any run that never settles makes the worst case "not settled".
        return np.where(np.isnan(values).any(axis=axis), np.nan, np.nanmax(values, axis=axis, initial=0.0))
    if np.all(np.isnan(values)):
        return np.nan
    fn = np.nanmin if name in WORST_IS_MIN else np.nanmax
    with np.errstate(all="ignore"):
        return fn(values, axis=axis)


def _json_value(name: str, value) -> float | int | None:
    value = float(value)
    if np.isnan(value):
        return None
    return int(value) if name == "collisions" else value


class MetricsAccumulator:
    """metrics.json of a scenario simulated in batches of runs (one batch or many: the same
    numbers): each batch is reduced to per-run values at once, the summary made at the end."""

    def __init__(self, band: float = 0.1, floor: float = STRING_AMPLIFICATION_FLOOR):
        self.band = band
        self.floor = floor
        self.tables: list[dict[str, np.ndarray]] = []
        self.events: list[dict] = []
        self.detection = None  # DetectionRuns over the runs so far
        self.detection_context = None  # (attack starts, links, delta, attack effects, detector)
        self.runs = 0

    def add(self, result: SimResult) -> None:
        """Reduce one batch (its runs follow those added before)."""
        self.tables.append(per_run_vehicle(result, self.band, self.floor))
        for ev in result.collisions:
            self.events.append({**ev.__dict__, "run": ev.run + self.runs})
        batch = detection_runs(result)
        if batch is not None:
            self.detection = batch if self.detection is None else self.detection.concat(batch)
            horizon = result.time[-1] if result.time.size else 0.0
            self.detection_context = (attack_starts(result.model, horizon), result.model.links,
                                      getattr(result.model.controller, "delta", 0.5),
                                      attack_effects(result.model, horizon), detector_of(result.model))
        self.runs += int(result.min_gap.shape[0])

    def per_run(self) -> dict[str, np.ndarray]:
        """One scalar per run and metric, the worst over followers (what ``per_run`` of
        metrics.json lists), plus ``collided`` (0/1) and, where the controller detects,
        ``detected`` (0/1: an attacked link flagged after its attack's start),
        ``detection_time`` (the earliest such flag after its start [s]) and
        ``false_positives`` (honest links flagged, attacked links flagged before the start)."""
        table = {name: np.concatenate([t[name] for t in self.tables]) for name in METRICS}
        out = {name: _per_run_overall(name, table[name]) for name in METRICS}
        out["collided"] = (out["collisions"] > 0).astype(float)
        if self.detection is not None:
            start = self.detection_context[0]
            attacked = np.isfinite(start)
            runs = self.detection
            out["false_positives"] = false_positives(runs, start).sum(axis=1).astype(float)
            if attacked.any():
                ttd = runs.first_flag_after_start[:, attacked] - start[None, attacked]
                hit = np.isfinite(ttd)
                out["detected"] = hit.any(axis=1).astype(float)
                out["detection_time"] = np.where(hit.any(axis=1), np.min(np.where(hit, ttd, np.inf), axis=1), np.nan)
        return out

    def finish(self) -> dict:
        table = {name: np.concatenate([t[name] for t in self.tables]) for name in METRICS}
        n_followers = table["min_gap"].shape[1]
        vehicles = []
        for i in range(n_followers):
            row = {"vehicle": i + 1}
            for name in METRICS:
                row[name] = _json_value(name, _worst(name, table[name][:, i], axis=0))
            vehicles.append(row)
        overall = {}
        for name in METRICS:
            per_vehicle = np.array([np.nan if v[name] is None else v[name] for v in vehicles], dtype=float)
            overall[name] = _json_value(name, _worst(name, per_vehicle, axis=0))
        metrics = {
            "runs": self.runs,
            "settling_band": self.band,
            "string_amplification_floor": self.floor,
            "overall": overall,
            "vehicles": vehicles,
            "collision_events": self.events,
        }
        if self.detection is not None:
            start, links, delta, effects, detector = self.detection_context
            metrics["detection"] = summarize_detection(self.detection, start, links, delta, None, effects, detector)
        if self.runs > 1:
            metrics["per_run"] = {
                name: [_json_value(name, x) for x in _per_run_overall(name, table[name])] for name in METRICS
            }
        return metrics


def compute_metrics(result: SimResult, band: float = 0.1, floor: float = STRING_AMPLIFICATION_FLOOR) -> dict:
    """metrics.json content: overall and per-vehicle worst cases, plus collision events."""
    acc = MetricsAccumulator(band, floor)
    acc.add(result)
    return acc.finish()


def _per_run_overall(name: str, values: np.ndarray) -> np.ndarray:
    return np.array([_worst(name, row, axis=0) for row in values], dtype=float)
