"""The comparison report: a metrics table and plots overlaying the controllers."""

from __future__ import annotations

from html import escape
from pathlib import Path

import numpy as np

from .page import CSS, fmt_number
from .platoon import METRIC_COLUMNS
from .style import DPI, FIGSIZE, save_figure


def compare_verdict(scenario: str, table: dict):
    """Which controller did best and worst on the spacing error, the smallest gap, and the
    collisions of each (table: controller -> overall metrics, as compare.json holds)."""
    from .verdict import Verdict, _g

    def pick(key, best):
        have = [(m[key], name) for name, m in table.items() if isinstance(m.get(key), (int, float))]
        return best(have) if have else None

    what = f"{len(table)} controllers on {scenario}"
    parts, warnings = [], []
    low, high = pick("spacing_error_max", min), pick("spacing_error_max", max)
    if low and high:
        parts.append(f"spacing error up to {_g(low[0], 'm')} with {low[1]} (the smallest) and {_g(high[0], 'm')} "
                     f"with {high[1]} (the largest)")
    gap = pick("min_gap", min)
    if gap:
        parts.append(f"smallest gap {_g(gap[0], 'm')} ({gap[1]})")
    crashed = {name: int(m["collisions"]) for name, m in table.items()
               if isinstance(m.get("collisions"), (int, float)) and m["collisions"] > 0}
    parts.append("no collision" if not crashed else
                 "collisions: " + ", ".join(f"{n} {c}" for n, c in crashed.items()))
    if crashed:
        warnings.append(f"{', '.join(crashed)} collided")
    return Verdict(f"{what}: " + "; ".join(parts) + " (worst over followers and runs).", tuple(warnings))


def write_compare_report(folder: Path, scenario: str, table: dict, outputs: dict) -> Path:
    """The comparison page: the verdict, the table, then the overlaid figures, drawn by the
    page (Plotly, plotly.js beside it) or, without Plotly, as PNGs."""
    from .verdict import verdict_html
    from .interactive import plotly_available, write_figures, write_plotly_asset
    from .page import Figure, figures_section

    plots = folder / "plots"
    specs = _figures(scenario, outputs)
    interactive = plotly_available()
    if interactive:
        write_plotly_asset(folder)
        write_figures(plots, specs)  # the figure data the page links to
        figures = [Figure(None, spec["caption"], plot=spec, name=spec["name"]) for spec in specs]
    else:
        figures = [Figure(f"plots/{p.name}", spec["caption"]) for p, spec in zip(_pngs(plots, scenario, outputs), specs)]
    head = "".join(f"<th>{escape(label)}{f' [{unit}]' if unit else ''}</th>" for label, unit in METRIC_COLUMNS.values())
    from .platoon import METRIC_MEANINGS

    meanings = ('<ul class="note columns">' + "".join(f"<li><b>{escape(METRIC_COLUMNS[k][0])}</b>: "
                                                      f"{escape(METRIC_MEANINGS[k])}</li>" for k in METRIC_COLUMNS
                                                      if k in METRIC_MEANINGS) + "</ul>")
    rows = []
    for name, metrics in table.items():
        cells = "".join(f"<td>{'—' if metrics.get(k) is None else escape(fmt_number(metrics[k]))}</td>"
                        for k in METRIC_COLUMNS)
        rows.append(f'<tr><td class="row"><a href="runs/{escape(name)}/report.html">{escape(name)}</a></td>{cells}</tr>')
    section = figures_section(figures, interactive=interactive)
    page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{escape(scenario)} — comparison</title>"
            f"<style>{CSS}</style></head><body><h1>{escape(scenario)}: controllers compared</h1>"
            + verdict_html(compare_verdict(scenario, table))
            + f"<p class='description'>Each controller's full run (report, data) is linked from its name. "
            f"Metrics are worst cases over followers and runs.</p>"
            f"<table class='metrics'><tr><th class='row'>controller</th>{head}</tr>{''.join(rows)}</table>{meanings}"
            f"{section.body}")
    if interactive:
        from .interactive import ASSET_DIR, DRAW_SCRIPT, PLOTLY_JS

        page += f'<script src="{ASSET_DIR}/{PLOTLY_JS}" charset="utf-8"></script><script>{DRAW_SCRIPT}</script>'
    page += "</body></html>\n"
    path = folder / "report.html"
    path.write_text(page, encoding="utf-8")
    (folder / "compare.md").write_text(_markdown(table))
    return path


def _series(res, what: str) -> np.ndarray:
    if what == "spacing_error":
        return res.spacing_error[:, 0, -1]
    if what == "worst":
        return np.abs(res.spacing_error[:, 0]).max(axis=1)
    return res.speed[:, 0, -1]


OVERLAYS = (("last_follower_spacing_error", "spacing_error", "spacing error of the last follower [m]",
             "last follower's spacing error", "m"),
            ("worst_spacing_error", "worst", "max |spacing error| over followers [m]", "worst spacing error", "m"),
            ("last_follower_speed", "speed", "speed of the last vehicle [m/s]", "last vehicle's speed", "m/s"))


def _figures(scenario: str, outputs: dict) -> list[dict]:
    """The overlays and the peak profile as Plotly specifications (run 0 of each controller)."""
    from . import interactive as ix

    palette = ix.colours(len(outputs))
    out = []
    for name, what, ylabel, title, unit in OVERLAYS:
        data = []
        for (controller, output), colour in zip(outputs.items(), palette):
            res = output.result
            grid = ix.PageGrid(res.time)
            trace = ix.line(grid, _series(res, what), controller, colour, unit=unit)
            trace.pop("xshared")
            trace["x"] = ix.times(grid.x)
            data.append(trace)
        out.append(ix.spec(name, f"{title.capitalize()} of each controller (run 0).", data,
                           ix.layout(f"{scenario}: {title} (run 0)", "time [s]", ylabel)))
    data = []
    for (controller, output), colour in zip(outputs.items(), palette):
        peaks = np.abs(output.result.spacing_error[:, 0]).max(axis=0)
        data.append({"type": "bar", "name": controller, "x": list(range(1, peaks.size + 1)), "y": ix.numbers(peaks),
                     "marker": {"color": colour}})
    lay = ix.layout(f"{scenario}: peak spacing error along the platoon (run 0)", "follower", "peak |spacing error| [m]")
    lay["barmode"] = "group"
    lay["xaxis"]["dtick"] = 1
    out.append(ix.spec("peak_spacing_error", "Peak |spacing error| of each follower: growing along the platoon is "
                       "string instability.", data, lay))
    return out


def _pngs(plots: Path, scenario: str, outputs: dict) -> list[Path]:
    written = [_overlay(plots / f"{name}.png", outputs, what, ylabel, f"{scenario}: {title}")
               for name, what, ylabel, title, _ in OVERLAYS]
    return written + [_bars(plots / "peak_spacing_error.png", outputs, scenario)]


def _markdown(table: dict) -> str:
    keys = list(METRIC_COLUMNS)
    lines = ["| controller | " + " | ".join(METRIC_COLUMNS[k][0] for k in keys) + " |",
             "|---|" + "---:|" * len(keys)]
    for name, m in table.items():
        lines.append(f"| {name} | " + " | ".join("—" if m.get(k) is None else fmt_number(m[k]) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def _figure():
    from .style import load_matplotlib

    load_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.grid(True, alpha=0.3, linewidth=0.6)
    return fig, ax


def _overlay(path: Path, outputs: dict, what: str, ylabel: str, title: str) -> Path:
    fig, ax = _figure()
    for name, out in outputs.items():
        ax.plot(out.result.time, _series(out.result, what), linewidth=1.0, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title + " (run 0)", fontsize="medium")
    ax.legend(fontsize="small")
    return save_figure(fig, path)


def _bars(path: Path, outputs: dict, scenario: str) -> Path:
    """Peak |spacing error| of each follower: a growing profile is string instability."""
    fig, ax = _figure()
    names = list(outputs)
    width = 0.8 / max(len(names), 1)
    for k, name in enumerate(names):
        peaks = np.abs(outputs[name].result.spacing_error[:, 0]).max(axis=0)
        ax.bar(np.arange(1, peaks.size + 1) + (k - (len(names) - 1) / 2) * width, peaks, width, label=name)
    ax.set_xlabel("follower")
    ax.set_ylabel("peak |spacing error| [m]")
    ax.set_title(f"{scenario}: peak spacing error along the platoon (run 0)", fontsize="medium")
    ax.legend(fontsize="small")
    return save_figure(fig, path)
