"""The platoon kind's part of ``report.html``: the metrics table, Algorithm 1's detection
outcome, the certificate, and the figures with their captions (the page shell is
:mod:`platoonlab.report.page`). Everything is read from the run folder's files.
"""

from __future__ import annotations

import math
from html import escape
from pathlib import Path

from .page import Figure, Section, fmt_number, fmt_value, load_json
from .plots import PLOT_NAMES, envelope_caption

#: Metric columns: key -> (label, unit).
METRIC_COLUMNS = {
    "spacing_error_rms": ("spacing error RMS", "m"),
    "spacing_error_max": ("spacing error max", "m"),
    "settling_time": ("settling time", "s"),
    "min_gap": ("min gap", "m"),
    "collisions": ("collisions", ""),
    "max_abs_jerk": ("max |jerk|", "m/s³"),
    "speed_error_rms": ("speed error RMS", "m/s"),
    "string_amplification": ("string amplification", "-"),
}
#: What each column means (analysis/metrics.py), shown under the table; e_i = gap - desired spacing.
METRIC_MEANINGS = {
    "spacing_error_rms": "root mean square of the spacing error e_i (gap minus desired spacing) over the run",
    "spacing_error_max": "largest |e_i| over the run",
    "settling_time": "first instant after which |e_i| stays inside the settling band",
    "min_gap": "smallest bumper-to-bumper gap to the vehicle ahead, over every simulation step",
    "collisions": "times the gap reached 0 m",
    "max_abs_jerk": "largest |da_i/dt| of the vehicle model",
    "speed_error_rms": "root mean square of v_i - v_0 (speed relative to the leader)",
    "string_amplification": "max |e_i| / max |e_(i-1)|: above 1, errors grow down the platoon",
}
_NULL_TITLE = {"settling_time": "not settled",
               "string_amplification": "n/a: the predecessor's peak spacing error is below the floor"}
#: Text of an empty cell where "—" would read as missing data.
_NULL_TEXT = {"string_amplification": "n/a"}
MAX_EVENTS = 20

CAPTIONS = {
    "positions": "Position of each vehicle over time.",
    "spacing_errors": "Spacing error of each follower (gap minus desired spacing); dotted lines: settling band.",
    "speeds": "Speed of each vehicle.",
    "accelerations": "Acceleration of each vehicle (solid) and its control command (thin dashed, same colour).",
    "gains": "Adaptive gains ρ, β, γ on each link (i←j: vehicle i uses information from vehicle j).",
    "information_age": "Age of the freshest information on each link i←j.",
    "detection": "Collaborative detection (Algorithm 1): while filled, observer i has flagged j and "
                 "(with mitigation) discards its information; shaded: attack windows.",
    "roc": "Detection rate of attacked links against false-alarm rate of honest links as the threshold δ varies "
           "(largest ε per run and link).",
}

def _metric_cell(key: str, value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        title = _NULL_TITLE.get(key, "undefined")
        return f'<td class="na" title="{escape(title)}">{escape(_NULL_TEXT.get(key, "—"))}</td>'
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return f"<td>{escape(fmt_value(value))}</td>"
    cls = ""
    if key == "collisions" and value > 0:
        cls = "bad"
    elif key == "min_gap" and value <= 0:
        cls = "bad"
    elif key == "string_amplification" and value > 1:
        cls = "warn"
    if isinstance(value, int) or (key == "collisions" and float(value).is_integer()):
        text = str(int(value))
    elif math.isinf(value):
        text = "∞" if value > 0 else "−∞"
    else:
        text = f"{value:.4g}"
    attr = f' class="{cls}"' if cls else ""
    return f"<td{attr}>{escape(text)}</td>"


def _metric_header(key: str) -> str:
    label, unit = METRIC_COLUMNS.get(key, (key.replace("_", " "), None))
    unit_html = f'<br><span class="unit">[{escape(unit)}]</span>' if unit else ""
    return f'<th title="{escape(key)}">{escape(label)}{unit_html}</th>'


def _metrics_section(metrics: dict) -> str:
    parts = []
    events = metrics.get("collision_events") or []
    if isinstance(events, list) and events:
        items = []
        for ev in events[:MAX_EVENTS]:
            items.append(f"<li>{escape(_fmt_event(ev))}</li>")
        more = len(events) - MAX_EVENTS
        if more > 0:
            items.append(f"<li>... and {more} more</li>")
        noun = "collision" if len(events) == 1 else "collisions"
        parts.append(f'<div class="alert"><strong>{len(events)} {noun} detected</strong> '
                     f"(gap ≤ 0 m):\n<ul>\n" + "\n".join(items) + "\n</ul></div>")

    overall = metrics.get("overall") if isinstance(metrics.get("overall"), dict) else {}
    vehicles = [v for v in (metrics.get("vehicles") or []) if isinstance(v, dict)]
    columns = [k for k in METRIC_COLUMNS if k in overall or any(k in v for v in vehicles)]
    for row in [overall, *vehicles]:
        columns += [k for k in row if k != "vehicle" and k not in columns]

    notes = []
    runs = metrics.get("runs")
    if isinstance(runs, int):
        notes.append("worst case over " + ("1 run" if runs == 1 else f"{runs} runs"))
    band = metrics.get("settling_band")
    if isinstance(band, (int, float)) and not isinstance(band, bool):
        notes.append(f"settling band ±{fmt_number(band)} m")
    floor = metrics.get("string_amplification_floor")
    if isinstance(floor, (int, float)) and not isinstance(floor, bool):
        notes.append(f"string amplification n/a where the predecessor's peak spacing error is below "
                     f"{fmt_number(floor)} m")
    notes.append("overall: worst over vehicles (collisions summed)")
    parts.append(f'<p class="note">{escape("; ".join(notes))}.</p>')

    if columns:
        head = '<tr><th class="row">vehicle</th>' + "".join(_metric_header(k) for k in columns) + "</tr>"
        body = []
        if overall:
            body.append('<tr class="overall"><td class="row">overall</td>'
                        + "".join(_metric_cell(k, overall.get(k)) for k in columns) + "</tr>")
        for v in vehicles:
            label = f"vehicle {v['vehicle']}" if "vehicle" in v else "vehicle ?"
            body.append(f'<tr><td class="row">{escape(label)}</td>'
                        + "".join(_metric_cell(k, v.get(k)) for k in columns) + "</tr>")
        parts.append('<table class="metrics">\n<thead>' + head + "</thead>\n<tbody>\n"
                     + "\n".join(body) + "\n</tbody>\n</table>")
        meanings = [f"<li><b>{escape(METRIC_COLUMNS[k][0])}</b>: {escape(METRIC_MEANINGS[k])}</li>"
                    for k in columns if k in METRIC_MEANINGS]
        if meanings:
            parts.append('<ul class="note columns">' + "".join(meanings) + "</ul>")

    per_run = metrics.get("per_run")
    if isinstance(per_run, dict) and per_run:
        keys = [k for k in METRIC_COLUMNS if k in per_run] + [k for k in per_run if k not in METRIC_COLUMNS]
        n = max((len(v) for v in per_run.values() if isinstance(v, list)), default=0)
        if n:
            head = '<tr><th class="row">run</th>' + "".join(_metric_header(k) for k in keys) + "</tr>"
            body = []
            for b in range(n):
                cells = []
                for k in keys:
                    vals = per_run[k] if isinstance(per_run[k], list) else []
                    cells.append(_metric_cell(k, vals[b] if b < len(vals) else None))
                body.append(f'<tr><td class="row">run {b}</td>' + "".join(cells) + "</tr>")
            parts.append("<details><summary>Per run (worst over vehicles)</summary>\n"
                         '<table class="metrics">\n<thead>' + head + "</thead>\n<tbody>\n"
                         + "\n".join(body) + "\n</tbody>\n</table></details>")
    return "\n".join(parts)


def _fmt_event(ev) -> str:
    if not isinstance(ev, dict):
        return fmt_value(ev)
    bits = []
    if "run" in ev:
        bits.append(f"run {fmt_value(ev['run'])}")
    if "vehicle" in ev:
        bits.append(f"vehicle {fmt_value(ev['vehicle'])}")
    if isinstance(ev.get("time"), (int, float)):
        bits.append(f"t = {ev['time']:.3f} s")
    elif "time" in ev:
        bits.append(f"t = {fmt_value(ev['time'])}")
    if isinstance(ev.get("gap"), (int, float)):
        bits.append(f"gap = {ev['gap']:.4g} m")
    elif "gap" in ev:
        bits.append(f"gap = {fmt_value(ev['gap'])}")
    bits += [f"{k} = {fmt_value(v)}" for k, v in ev.items() if k not in ("run", "vehicle", "time", "gap")]
    return ", ".join(bits)


EFFECTS = {"content": "changes what the controller reads", "motion": "hijacks the target's motion",
           "availability": "fewer or later beacons, all true (nothing to detect)",
           "none": "changes nothing the controller reads (no effect)"}


def _attack_effects(attacks: list) -> str:
    """One row per attack: its effect on what the controller reads, and its detection."""
    if not attacks:
        return ""
    rows = ["<tr><th class='row'>attack</th><th>targets</th><th>start [s]</th><th>effect</th>"
            "<th>detected</th><th>time to detect, mean / max [s]</th></tr>"]
    for a in attacks:
        d = a.get("detection")
        if isinstance(d, dict):
            found = f"{d.get('detected')} of {d.get('of')}"
            ttd = " / ".join("—" if d.get(k) is None else fmt_number(d.get(k))
                             for k in ("time_to_detect_mean", "time_to_detect_max"))
        else:
            found, ttd = "n/a", "n/a"
        cells = [a.get("targets"), fmt_number(a.get("start")), EFFECTS.get(a.get("effect"), a.get("effect")), found, ttd]
        rows.append(f"<tr><td class='row'>{escape(str(a.get('type')))}</td>"
                    + "".join(f"<td>{escape(str(c))}</td>" for c in cells) + "</tr>")
    return "<table class='metrics'>" + "".join(rows) + "</table>"


def _detection_section(det: dict) -> str:
    """The detector's outcome: each attack's effect, per attacked link when it was detected; false positives."""
    rule = ("Predictive detector (flag when the score exceeds 1)" if det.get("detector") == "predictive"
            else f'Algorithm 1, threshold delta = {escape(fmt_number(det.get("delta")))} m')
    head = (f'<p class="note">{rule}, over '
            f'{escape(str(det.get("runs")))} run(s): {escape(str(det.get("false_positives")))} false positive(s) '
            f'in {escape(str(det.get("false_alarm_runs")))} run(s)')
    fp = det.get("false_positive_links") or []
    head += (f" (links {escape(', '.join(fp[:12]))}{' ...' if len(fp) > 12 else ''})" if fp else "") + ".</p>"
    head += _attack_effects(det.get("attacks") or [])
    links = det.get("attacked_links") or {}
    if not links:
        return head + '<p class="note">No attack changes what the controller reads.</p>'
    rows = ["<tr><th class='row'>observer ← attacked</th><th>attack start [s]</th><th>detected runs</th>"
            "<th>time to detect, mean [s]</th><th>max [s]</th></tr>"]
    for link, v in links.items():
        cells = [v.get("attack_start"), v.get("detected_runs"), v.get("time_to_detect_mean"), v.get("time_to_detect_max")]
        rows.append(f"<tr><td class='row'>{escape(link)}</td>" + "".join(
            f"<td>{'—' if c is None else escape(fmt_number(c))}</td>" for c in cells) + "</tr>")
    return head + "<table class='metrics'>" + "".join(rows) + "</table>"


def figures(run_dir: Path, runs) -> list[Figure]:
    """The plots of ``run_dir/plots`` in report order, with their captions."""
    plots_dir = run_dir / "plots"
    names = [n for n in PLOT_NAMES if (plots_dir / f"{n}.png").is_file()]
    extra = sorted(p.stem for p in plots_dir.glob("*.png") if p.stem not in PLOT_NAMES) if plots_dir.is_dir() else []
    multi = isinstance(runs, int) and runs > 1
    out = []
    for name in names + extra:
        caption = CAPTIONS.get(name, name.replace("_", " "))
        if multi:
            caption += (envelope_caption(runs) if name in ("spacing_errors", "speeds")
                        else " Run 0 shown.")
        out.append(Figure(f"plots/{name}.png", caption))
    return out


def interactive_figures(run_dir: Path) -> list[Figure]:
    """The interactive figures of ``plots/figures.json``, each with its PNG when there is one."""
    from .interactive import read_figures

    out = []
    for spec in read_figures(run_dir):
        png = spec.get("png")
        png = png if isinstance(png, str) and (run_dir / png).is_file() else None
        out.append(Figure(png, str(spec.get("caption", "")), plot=spec, name=str(spec.get("name", "figure"))))
    return out


def animation_figures(run_dir: Path) -> list[Figure]:
    """The bird's-eye animation: the scene the page plays (its video linked when ``--static``
    wrote one), else the video alone."""
    from .birdseye import ANIMATION_CAPTION
    from .scene import read_scene

    videos = [f"plots/{n}" for n in ("animation.mp4", "animation.gif") if (run_dir / "plots" / n).is_file()]
    scene = read_scene(run_dir)
    if scene is not None:
        return [Figure(videos[0] if videos else None, ANIMATION_CAPTION, scene=scene, name="animation")]
    return [Figure(videos[0], ANIMATION_CAPTION)] if videos else []


def _range(low, high, unit: str) -> str:
    if isinstance(low, list) or isinstance(high, list):
        return f"per vehicle (scenario.toml) {unit}"
    return f"[{fmt_number(low)}, {fmt_number(high)}] {unit}"


def _per_vehicle(value, unit: str) -> str:
    if isinstance(value, list):
        return ", ".join(fmt_number(v) for v in value) + f" {unit} (leader first)"
    return f"{fmt_number(value)} {unit}"


def vehicles_note(run_dir: Path) -> str:
    """One sentence naming the vehicle model and its parameters, from scenario.toml ("" without it)."""
    import tomllib

    try:
        sc = tomllib.loads((Path(run_dir) / "scenario.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return ""
    p = sc.get("platoon")
    if not isinstance(p, dict) or "followers" not in p:
        return ""
    dyn = (p.get("dynamics") or {}).get("type", "lag")
    if dyn == "nonlinear":
        d = p["dynamics"]
        model = (f"nonlinear longitudinal model (Yan 2020 eqs. 1-7: engine lag, air drag, rolling resistance; "
                 f"feedback-linearizing throttle), mass {_per_vehicle(d.get('mass', 1500.0), 'kg')}, "
                 f"engine lag {_per_vehicle(p.get('lag', 0.5), 's')}")
    else:
        model = f"third-order lag model a' = (u - a)/T, T = {_per_vehicle(p.get('lag', 0.5), 's')}"
    leader = (sc.get("leader") or {}).get("type", "?")
    n = int(p["followers"])
    return (f"Vehicles: 0 is the leader ({leader} profile), 1-{n} the followers; {model}; "
            f"length {_per_vehicle(p.get('length', 4.0), 'm')}; acceleration command "
            f"{_range(p.get('u_min', -8.0), p.get('u_max', 2.5), 'm/s²')}.")


def sections(run_dir: Path, metrics: dict | None) -> list[Section]:
    """Metrics, Detection (when Algorithm 1 ran), Real time (a deployed run) and Certificate (when
    ``run --certify``)."""
    note = vehicles_note(run_dir)
    out = [Section("Metrics", (f'<p class="note">{escape(note)}</p>' if note else "")
                   + (_metrics_section(metrics) if metrics is not None
                      else '<p class="note">No metrics.json in this folder.</p>'))]
    if metrics is not None and isinstance(metrics.get("detection"), dict):
        out.append(Section("Detection", _detection_section(metrics["detection"])))
    if metrics is not None and isinstance(metrics.get("realtime"), dict):  # a deployed run (platoonlab deploy)
        from .realtime import realtime_section

        out.append(Section("Real time", realtime_section(metrics["realtime"])))
    certificate = load_json(run_dir / "certificate" / "certificate.json")
    if isinstance(certificate, dict) and "bounds" in certificate:
        from .certificate import certificate_section

        html = certificate_section(certificate, "certificate/plots")
        heading, _, body = html.partition("</h2>")
        out.append(Section(heading.replace("<h2>", "").strip() or "Certificate", body))
    return out
