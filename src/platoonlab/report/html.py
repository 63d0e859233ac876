"""``report.html``: a self-contained page (inline CSS, no JavaScript, no external resources)
rendered only from the files of a run folder, so it can be re-rendered at any time.
"""

from __future__ import annotations

import json
import math
import os
from html import escape
from pathlib import Path

from .. import __version__
from ..core.errors import InputError
from .plots import PLOT_NAMES, write_plots

#: Preferred order of manifest keys (unknown extra keys follow in file order).
MANIFEST_ORDER = ("scenario_name", "description", "source", "scenario_sha256", "seed", "runs",
                  "integrator", "dt", "duration", "record_period", "n_vehicles", "topology",
                  "controller", "network", "created", "elapsed_seconds", "platoonlab_version")
_MANIFEST_UNITS = {"dt": "s", "duration": "s", "record_period": "s", "elapsed_seconds": "s"}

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
_NULL_TITLE = {"settling_time": "not settled", "string_amplification": "undefined"}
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

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto;
       max-width: 1080px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { margin-bottom: 0.2em; }
h2 { border-bottom: 1px solid #ddd; padding-bottom: 0.2em; margin-top: 1.8em; }
p.description { color: #444; margin-top: 0; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.3em 0.6em; text-align: left; vertical-align: top; }
th { background: #f4f4f4; }
table.metrics td { text-align: right; font-variant-numeric: tabular-nums; }
table.metrics th { text-align: center; }
table.metrics th.row, table.metrics td.row { text-align: left; white-space: nowrap; }
table.metrics tr.overall td { font-weight: 600; background: #fafafa; }
table.kv th { white-space: nowrap; font-family: ui-monospace, monospace; font-weight: normal; }
td.na { color: #888; }
td.bad { color: #b00020; font-weight: 600; }
td.warn { color: #a85b00; }
.unit { font-weight: normal; color: #666; font-size: 0.9em; }
.alert { border: 1px solid #b00020; background: #fdecee; color: #6d0014; padding: 0.6em 1em;
         margin: 1em 0; border-radius: 4px; }
.alert ul { margin: 0.3em 0; }
.note { color: #666; font-size: 0.9em; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { color: #444; font-size: 0.9em; }
pre { background: #f7f7f7; border: 1px solid #e4e4e4; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
code, .mono { font-family: ui-monospace, SFMono-Regular, Menlo, monospace; }
footer { margin-top: 3em; color: #888; font-size: 0.8em; }
"""


def _load_json(path: Path):
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=str(path)) from None
    except ValueError as exc:
        raise InputError(f"invalid JSON: {exc}", source=str(path)) from None


def _fmt_number(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    return f"{value:.6g}"


def _fmt_value(value) -> str:
    """Plain text of a manifest value (not yet escaped)."""
    if value is None:
        return "—"
    if isinstance(value, (bool, int, float)):
        return _fmt_number(value)
    if isinstance(value, str):
        return value
    return json.dumps(value, ensure_ascii=False, sort_keys=False)


def _manifest_table(manifest: dict) -> str:
    keys = [k for k in MANIFEST_ORDER if k in manifest]
    keys += [k for k in manifest if k not in keys]
    rows = []
    for key in keys:
        if key == "description":
            continue  # shown under the title
        value = manifest[key]
        text = escape(_fmt_value(value))
        unit = _MANIFEST_UNITS.get(key)
        if unit and isinstance(value, (int, float)) and not isinstance(value, bool):
            text += f" {escape(unit)}"
        cls = ' class="mono"' if key in ("scenario_sha256", "source") else ""
        rows.append(f"<tr><th>{escape(str(key))}</th><td{cls}>{text}</td></tr>")
    if not rows:
        return '<p class="note">manifest.json is empty.</p>'
    return '<table class="kv">\n' + "\n".join(rows) + "\n</table>"


def _metric_cell(key: str, value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        title = _NULL_TITLE.get(key, "undefined")
        return f'<td class="na" title="{escape(title)}">—</td>'
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return f"<td>{escape(_fmt_value(value))}</td>"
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
        notes.append(f"settling band ±{_fmt_number(band)} m")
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
        return _fmt_value(ev)
    bits = []
    if "run" in ev:
        bits.append(f"run {_fmt_value(ev['run'])}")
    if "vehicle" in ev:
        bits.append(f"vehicle {_fmt_value(ev['vehicle'])}")
    if isinstance(ev.get("time"), (int, float)):
        bits.append(f"t = {ev['time']:.3f} s")
    elif "time" in ev:
        bits.append(f"t = {_fmt_value(ev['time'])}")
    if isinstance(ev.get("gap"), (int, float)):
        bits.append(f"gap = {ev['gap']:.4g} m")
    elif "gap" in ev:
        bits.append(f"gap = {_fmt_value(ev['gap'])}")
    bits += [f"{k} = {_fmt_value(v)}" for k, v in ev.items() if k not in ("run", "vehicle", "time", "gap")]
    return ", ".join(bits)


def _plots_section(plots_dir: Path, runs) -> str:
    names = [n for n in PLOT_NAMES if (plots_dir / f"{n}.png").is_file()]
    extra = sorted(p.stem for p in plots_dir.glob("*.png") if p.stem not in PLOT_NAMES) if plots_dir.is_dir() else []
    if not names and not extra:
        return '<p class="note">No plots.</p>'
    multi = isinstance(runs, int) and runs > 1
    figures = []
    for name in names + extra:
        caption = CAPTIONS.get(name, name.replace("_", " "))
        if multi:
            caption += (f" Lines: run 0; shaded: min–max over {runs} runs." if name in ("spacing_errors", "speeds")
                        else " Run 0 shown.")
        src = escape(f"plots/{name}.png")
        figures.append(f'<figure id="plot-{escape(name)}"><img src="{src}" alt="{escape(name)}" loading="lazy">'
                       f"<figcaption>{escape(caption)}</figcaption></figure>")
    return "\n".join(figures)


def _detection_section(det: dict) -> str:
    """Algorithm 1's outcome: per attacked link, when it was detected; false positives."""
    head = (f'<p class="note">Threshold delta = {escape(_fmt_number(det.get("delta")))} m over '
            f'{escape(str(det.get("runs")))} run(s): {escape(str(det.get("false_positives")))} false positive(s) '
            f'in {escape(str(det.get("false_alarm_runs")))} run(s)')
    fp = det.get("false_positive_links") or []
    head += (f" (links {escape(', '.join(fp[:12]))}{' ...' if len(fp) > 12 else ''})" if fp else "") + ".</p>"
    links = det.get("attacked_links") or {}
    if not links:
        return head + '<p class="note">No payload or actuator attack in this scenario.</p>'
    rows = ["<tr><th class='row'>observer ← attacked</th><th>attack start [s]</th><th>detected runs</th>"
            "<th>time to detect, mean [s]</th><th>max [s]</th></tr>"]
    for link, v in links.items():
        cells = [v.get("attack_start"), v.get("detected_runs"), v.get("time_to_detect_mean"), v.get("time_to_detect_max")]
        rows.append(f"<tr><td class='row'>{escape(link)}</td>" + "".join(
            f"<td>{'—' if c is None else escape(_fmt_number(c))}</td>" for c in cells) + "</tr>")
    return head + "<table class='metrics'>" + "".join(rows) + "</table>"


def render_report(run_dir: Path) -> str:
    """The HTML text of the report of ``run_dir`` (plots are referenced, not regenerated)."""
    run_dir = Path(run_dir)
    manifest = _load_json(run_dir / "manifest.json")
    manifest = manifest if isinstance(manifest, dict) else {}
    metrics = _load_json(run_dir / "metrics.json")
    metrics = metrics if isinstance(metrics, dict) else None
    name = str(manifest.get("scenario_name") or run_dir.name)
    description = manifest.get("description")

    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{escape(name)} — platoonlab report</title>", f"<style>{CSS}</style>", "</head>", "<body>",
           f"<h1>{escape(name)}</h1>"]
    if description:
        out.append(f'<p class="description">{escape(str(description))}</p>')

    out.append("<h2>Run</h2>")
    out.append(_manifest_table(manifest) if manifest else '<p class="note">No manifest.json in this folder.</p>')

    out.append("<h2>Metrics</h2>")
    out.append(_metrics_section(metrics) if metrics is not None
               else '<p class="note">No metrics.json in this folder.</p>')

    if metrics is not None and isinstance(metrics.get("detection"), dict):
        out.append("<h2>Detection</h2>")
        out.append(_detection_section(metrics["detection"]))

    certificate = _load_json(run_dir / "certificate" / "certificate.json")
    if isinstance(certificate, dict) and "bounds" in certificate:
        from .certificate import certificate_section

        out.append(certificate_section(certificate, "certificate/plots"))

    out.append("<h2>Plots</h2>")
    runs = metrics.get("runs") if metrics else manifest.get("runs")
    out.append(_plots_section(run_dir / "plots", runs))

    out.append("<h2>Scenario</h2>")
    toml_path = run_dir / "scenario.toml"
    if toml_path.is_file():
        try:
            toml = toml_path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read: {exc}", source=str(toml_path)) from None
        out.append("<details><summary>Resolved scenario (scenario.toml)</summary>\n"
                   f"<pre><code>{escape(toml)}</code></pre></details>")
    else:
        out.append('<p class="note">No scenario.toml in this folder.</p>')

    out.append(f"<footer>Rendered by platoonlab {escape(__version__)} from the files of this run folder."
               "</footer>")
    out += ["</body>", "</html>", ""]
    return "\n".join(out)


def write_report(run_dir: Path, replot: bool = True) -> Path:
    """Write ``run_dir/report.html`` (atomically) and return its path.

    The plots are (re)drawn first when ``replot`` is true or ``run_dir/plots`` is missing.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError("no such run folder", source=str(run_dir))
    if replot or not (run_dir / "plots").is_dir():
        write_plots(run_dir)
    text = render_report(run_dir)
    path = run_dir / "report.html"
    tmp = run_dir / "report.html.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path
