"""The comparison report: a metrics table and plots overlaying the controllers."""

from __future__ import annotations

from html import escape
from pathlib import Path

import numpy as np

from .page import CSS, fmt_number
from .platoon import METRIC_COLUMNS
from .style import DPI, FIGSIZE, save_figure


def write_compare_report(folder: Path, scenario: str, table: dict, outputs: dict) -> Path:
    plots = folder / "plots"
    written = [_overlay(plots / "last_follower_spacing_error.png", outputs, "spacing_error",
                        "spacing error of the last follower [m]", f"{scenario}: last follower's spacing error"),
               _overlay(plots / "worst_spacing_error.png", outputs, "worst",
                        "max |spacing error| over followers [m]", f"{scenario}: worst spacing error"),
               _overlay(plots / "last_follower_speed.png", outputs, "speed", "speed of the last vehicle [m/s]",
                        f"{scenario}: last vehicle's speed"),
               _bars(plots / "peak_spacing_error.png", outputs, scenario)]
    head = "".join(f"<th>{escape(label)}{f' [{unit}]' if unit else ''}</th>" for label, unit in METRIC_COLUMNS.values())
    rows = []
    for name, metrics in table.items():
        cells = "".join(f"<td>{'—' if metrics.get(k) is None else escape(fmt_number(metrics[k]))}</td>"
                        for k in METRIC_COLUMNS)
        rows.append(f'<tr><td class="row"><a href="runs/{escape(name)}/report.html">{escape(name)}</a></td>{cells}</tr>')
    figures = "".join(f'<figure><img src="plots/{p.name}" alt="{escape(p.stem)}"></figure>' for p in written)
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{escape(scenario)} — comparison</title>"
            f"<style>{CSS}</style></head><body><h1>{escape(scenario)}: controllers compared</h1>"
            f"<p class='description'>Each controller's full run (report, data) is linked from its name. "
            f"Metrics are worst cases over followers and runs.</p>"
            f"<table class='metrics'><tr><th class='row'>controller</th>{head}</tr>{''.join(rows)}</table>"
            f"{figures}</body></html>\n")
    path = folder / "report.html"
    path.write_text(page)
    (folder / "compare.md").write_text(_markdown(table))
    return path


def _markdown(table: dict) -> str:
    keys = list(METRIC_COLUMNS)
    lines = ["| controller | " + " | ".join(METRIC_COLUMNS[k][0] for k in keys) + " |",
             "|---|" + "---:|" * len(keys)]
    for name, m in table.items():
        lines.append(f"| {name} | " + " | ".join("—" if m.get(k) is None else fmt_number(m[k]) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def _figure():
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
        res = out.result
        if what == "spacing_error":
            y = res.spacing_error[:, 0, -1]
        elif what == "worst":
            y = np.abs(res.spacing_error[:, 0]).max(axis=1)
        else:
            y = res.speed[:, 0, -1]
        ax.plot(res.time, y, linewidth=1.0, label=name)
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
