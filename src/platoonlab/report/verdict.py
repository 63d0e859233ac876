"""What happened in a run, in a sentence with the numbers that matter for its kind, and the
warnings where its behaviour contradicts the scenario: the first thing the page and the
terminal show. Built from manifest.json and metrics.json alone (as the page is).

- platoon: worst spacing error (and RMS), smallest gap, collisions; with detection, each
  attack's detected links and time to detect **beside** the false alarms on honest links;
- junction: vehicles cleared, conflicts in the conflicting area (and without coordination),
  the smallest crossing gap, the mean delay; detection as for a platoon;
- warnings: the leader's profile asks for more than its command limits, or its speed
  strays from the profile (it cannot do what the scenario describes); false alarms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The leader "does not follow its profile" beyond this speed error: 1 m/s, or a quarter of
#: the profile's speed range (a speed loop tracking a feasible sinusoid lags it by ~20 %).
LEADER_SPEED_TOLERANCE = 1.0  # [m/s]
LEADER_RANGE_SHARE = 0.25


@dataclass(frozen=True)
class Verdict:
    sentence: str
    warnings: tuple[str, ...] = ()


def _g(value, unit: str = "", digits: int = 3) -> str:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return "n/a"
    if math.isinf(value):
        return "∞"
    if math.isnan(value):
        return "n/a"
    text = f"{value:.{digits}g}"
    return f"{text} {unit}" if unit else text


def _plural(n, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def leader_warnings(leader) -> list[str]:
    """The leader cannot do what the scenario describes (manifest ``leader``)."""
    if not isinstance(leader, dict):
        return []
    out = []
    lo, hi = (leader.get("command_limits") or [None, None])[:2]
    a_lo, a_hi = (leader.get("profile_accel_range") or [None, None])[:2]
    numbers = all(isinstance(x, (int, float)) for x in (lo, hi, a_lo, a_hi))
    if numbers and (a_hi > hi + 1e-9 or a_lo < lo - 1e-9):
        out.append(f"the leader's profile asks for accelerations of {_g(a_lo)} to {_g(a_hi)} m/s² beyond its "
                   f"command limits ({_g(lo)} to {_g(hi)} m/s²): it cannot follow the profile")
    error = leader.get("speed_error_max")
    v_lo, v_hi = (leader.get("profile_speed_range") or [0.0, 0.0])[:2]
    if isinstance(error, (int, float)) and isinstance(v_lo, (int, float)) and isinstance(v_hi, (int, float)):
        tolerance = max(LEADER_SPEED_TOLERANCE, LEADER_RANGE_SHARE * (v_hi - v_lo))
        if error > tolerance:
            out.append(f"the leader's speed strays up to {_g(error, 'm/s')} from its profile "
                       f"({_g(v_lo)} to {_g(v_hi)} m/s): the run is not the scenario it describes")
    return out


def detection_clause(det) -> tuple[str, list[str]]:
    """Each attack's detection beside the false alarms, and a warning for false alarms."""
    if not isinstance(det, dict):
        return "", []
    detector = "the predictive detector" if det.get("detector") == "predictive" else \
        f"Algorithm 1 (δ = {_g(det.get('delta'), 'm')})"
    parts = []
    for a in det.get("attacks") or []:
        d = a.get("detection")
        targets = ", ".join(str(t) for t in a.get("targets") or []) or "?"
        what = f"{a.get('type')} on vehicle {targets} from t = {_g(a.get('start'), 's')}"
        if isinstance(d, dict):
            ttd = d.get("time_to_detect_mean")
            parts.append(f"{what}: {d.get('detected')} of {d.get('of')} attacked links detected"
                         + (f" (mean {_g(ttd, 's')} after the start)" if isinstance(ttd, (int, float)) else ""))
        else:
            parts.append(f"{what}: nothing to detect ({a.get('effect')})")
    attacked = det.get("attacked_links")
    if not parts and isinstance(attacked, dict) and attacked:  # the junction's: per attacked link only
        detected = sum(1 for row in attacked.values() if isinstance(row, dict) and (row.get("detected_runs") or 0) > 0)
        times = [row.get("time_to_detect_mean") for row in attacked.values() if isinstance(row, dict)]
        times = [t for t in times if isinstance(t, (int, float))]
        parts.append(f"{detected} of {len(attacked)} attacked links detected"
                     + (f" (mean {_g(sum(times) / len(times), 's')} after the lie starts)" if times else ""))
    fp, runs, far = det.get("false_positives"), det.get("runs"), det.get("false_alarm_runs")
    links = det.get("false_positive_links") or []
    alarms = (f"{_plural(fp, 'false alarm')} on honest links" + (f" ({len(links)} links)" if links else "")
              + (f" in {far} of {_plural(runs, 'run')}" if isinstance(runs, int) and isinstance(far, int) and fp
                 else ""))
    clause = f"{detector}: " + "; ".join(parts + [alarms]) if parts else f"{detector}, no attack: {alarms}"
    warnings = [f"{detector} flagged honest vehicles: {_plural(fp, 'false alarm')}"] if isinstance(fp, int) and fp else []
    return clause, warnings


def platoon_verdict(manifest: dict, metrics: dict | None) -> Verdict:
    runs = manifest.get("runs")
    what = (f"{_plural(runs, 'run') if isinstance(runs, int) else 'a run'} of {manifest.get('controller', '?')} "
            f"on {str(manifest.get('topology', '?')).upper()}")
    warnings = leader_warnings(manifest.get("leader"))
    if not isinstance(metrics, dict) or not isinstance(metrics.get("overall"), dict):
        return Verdict(f"{what}: no metrics.", tuple(warnings))
    m = metrics["overall"]
    collisions = m.get("collisions")
    crash = ("no collision" if collisions == 0 else
             f"{_plural(int(collisions), 'collision')}" if isinstance(collisions, (int, float)) else "collisions n/a")
    worst = "worst over " + ("the runs and " if isinstance(runs, int) and runs > 1 else "") + "followers"
    sentence = (f"{what}: spacing error up to {_g(m.get('spacing_error_max'), 'm')} (RMS "
                f"{_g(m.get('spacing_error_rms'), 'm')}), smallest gap {_g(m.get('min_gap'), 'm')}, {crash} "
                f"({worst}).")
    clause, alarms = detection_clause(metrics.get("detection"))
    if clause:
        sentence += f" Detection by {clause}."
    return Verdict(sentence, tuple(warnings + alarms))


def junction_verdict(manifest: dict, metrics: dict | None) -> Verdict:
    runs = manifest.get("runs")
    what = f"{_plural(runs, 'run') if isinstance(runs, int) else 'a run'} of {manifest.get('control', '?')}"
    if not isinstance(metrics, dict) or not isinstance(metrics.get("overall"), dict):
        return Verdict(f"{what}: no metrics.")
    m = metrics["overall"]
    conflicts = m.get("conflicts")
    sentence = (f"{what}: {_plural(m.get('cleared', '?'), 'vehicle')} crossed, "
                f"{_plural(conflicts, 'conflict') if isinstance(conflicts, int) else 'conflicts n/a'} in the "
                "conflicting area")
    if isinstance(m.get("conflicts_baseline"), int):
        sentence += f" ({m['conflicts_baseline']} without coordination)"
    sentence += (f", smallest crossing gap {_g(m.get('min_crossing_gap'), 's')}, mean delay "
                 f"{_g(m.get('mean_delay'), 's')} per vehicle.")
    clause, warnings = detection_clause(m.get("detection"))
    if clause:
        sentence += f" Detection by {clause}."
    if isinstance(conflicts, int) and conflicts:
        warnings = [f"{_plural(conflicts, 'conflict')}: vehicles on conflicting routes in the area at once"] + warnings
    return Verdict(sentence, tuple(warnings))


def manoeuvre_verdict(manifest: dict, metrics: dict | None) -> Verdict:
    runs = manifest.get("runs")
    what = f"{_plural(runs, 'run') if isinstance(runs, int) else 'a run'} of {', '.join(manifest.get('manoeuvres') or ['?'])}"
    if not isinstance(metrics, dict) or not metrics.get("manoeuvres"):
        return Verdict(f"{what}: no metrics.")
    clauses = [f"{m.get('type')} of vehicle {m.get('vehicle')} completed in {m.get('completed')} of {m.get('runs')} runs"
               f" (mean {_g(m.get('duration_mean'), 's')})" for m in metrics["manoeuvres"]]
    collided = metrics.get("collision_runs")
    sentence = (f"{what}: " + "; ".join(clauses) + f", {_plural(collided, 'collision run')}, smallest gap "
                f"{_g(metrics.get('min_gap'), 'm')}.")
    warnings = [f"{_plural(collided, 'run')} with a collision"] if isinstance(collided, int) and collided else []
    warnings += [f"{m.get('type')} incomplete in {m['runs'] - m['completed']} run(s)" for m in metrics["manoeuvres"]
                 if isinstance(m.get("runs"), int) and isinstance(m.get("completed"), int) and m["completed"] < m["runs"]]
    return Verdict(sentence, tuple(warnings))


VERDICTS = {"platoon": platoon_verdict, "junction": junction_verdict, "manoeuvre": manoeuvre_verdict}


def verdict(manifest: dict, metrics: dict | None) -> Verdict:
    """The verdict of a run folder of any kind (a platoon when the manifest names none)."""
    return VERDICTS.get(manifest.get("kind", "platoon"), platoon_verdict)(manifest, metrics)


def verdict_html(v: Verdict) -> str:
    from html import escape

    warnings = "".join(f"<li>{escape(w)}</li>" for w in v.warnings)
    return (f'<div class="verdict" id="verdict"><p>{escape(v.sentence)}</p>'
            + (f'<ul class="warnings">{warnings}</ul>' if warnings else "") + "</div>")


def verdict_lines(v: Verdict) -> list[str]:
    """The verdict for the terminal: the sentence, then one line per warning."""
    return [f"  {v.sentence}"] + [f"  WARNING: {w}" for w in v.warnings]
