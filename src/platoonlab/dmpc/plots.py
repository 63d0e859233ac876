"""The paper's Figures 2-6 for a DMPC run, and the report page.

Fig. 2 positions and tracking errors, Fig. 3 speeds and speed errors, Fig. 4 accelerations
and acceleration errors, Fig. 5 jerks Delta a, Fig. 6 inputs u; the constraint bounds as
dashed lines. Plus the optimization instants with their delays n_k. Drawn on plain
matplotlib Figures through FigureCanvasAgg (no pyplot state), like report/plots.py.
"""

from __future__ import annotations

import json
from html import escape
from pathlib import Path

import numpy as np

from ..report.html import CSS, _fmt_number
from ..report.plots import DPI, FIGSIZE, _save
from .metrics import delta_a


def _figure(panels: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(FIGSIZE[0], FIGSIZE[1] * (0.75 if panels == 2 else 1.0)), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, panels, squeeze=False)[0]
    for ax in axes:
        ax.grid(True, alpha=0.3, linewidth=0.6)
        ax.set_xlabel("time [s]")
    return fig, axes


def _lines(ax, t, values, first: int):
    for c in range(values.shape[1]):
        label = "L0" if first + c == 0 else f"F{first + c}"
        ax.plot(t, values[:, c], linewidth=1.0, label=label, color=f"C{first + c}")
    ax.legend(fontsize="x-small", ncol=2)


def _bounds(ax, lo, hi, label="bounds"):
    ax.axhline(lo, color="0.3", linestyle="--", linewidth=0.9, label=label)
    ax.axhline(hi, color="0.3", linestyle="--", linewidth=0.9)


def state_figure(path: Path, run, c: int, name: str, unit: str, bounds=None, title="") -> Path:
    """(a) the vehicles' state component c, (b) the followers' errors to the desired values."""
    fig, (ax, ax_e) = _figure(2)
    _lines(ax, run.time, run.states[:, :, c], 0)
    if bounds is not None:
        _bounds(ax, *bounds)
        ax.legend(fontsize="x-small", ncol=2)
    _lines(ax_e, run.time, run.states[:, 1:, c] - run.desired[:, 1:, c], 1)
    ax.set_ylabel(f"{name} [{unit}]")
    ax_e.set_ylabel(f"{name} error [{unit}]")
    ax.set_title("(a)", fontsize="small")
    ax_e.set_title("(b)", fontsize="small")
    fig.suptitle(title, fontsize="medium")
    return _save(fig, path)


def series_figure(path: Path, t, values, ylabel: str, bounds, title: str) -> Path:
    fig, (ax,) = _figure(1)
    _lines(ax, t, values, 1)
    _bounds(ax, *bounds)
    ax.legend(fontsize="x-small", ncol=2)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    return _save(fig, path)


def delays_figure(path: Path, run, T: float, title: str) -> Path:
    fig, (ax,) = _figure(1)
    k = np.array([k for k, _, _ in run.rounds])
    n = np.array([n for _, n, _ in run.rounds])
    ax.stem(k * T, n * T, basefmt=" ")
    ax.set_ylabel("delay n_k T [s]")
    ax.set_title(title, fontsize="medium")
    return _save(fig, path)


def write_plots(folder: Path, output) -> list[Path]:
    sc, run = output.loaded.scenario, output.run
    b = sc.bounds
    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    jerk_unit = "Δa per step [m/s²]" if b.jerk_per_step else "jerk [m/s³]"
    jerk = delta_a(run) / (1.0 if b.jerk_per_step else sc.T)
    return [
        state_figure(plots / "positions.png", run, 0, "position", "m", title=f"{sc.name}: positions (Fig. 2)"),
        state_figure(plots / "speeds.png", run, 1, "speed", "m/s", b.v, f"{sc.name}: speeds (Fig. 3)"),
        state_figure(plots / "accelerations.png", run, 2, "acceleration", "m/s²", b.a,
                     f"{sc.name}: accelerations (Fig. 4)"),
        series_figure(plots / "jerks.png", run.time[1:], jerk, jerk_unit, b.jerk, f"{sc.name}: jerks (Fig. 5)"),
        series_figure(plots / "inputs.png", run.time[:-1], run.inputs[:, 1:], "u [m/s²]", b.u,
                      f"{sc.name}: inputs (Fig. 6)"),
        delays_figure(plots / "delays.png", run, sc.T, f"{sc.name}: optimization instants and delays n_k T"),
    ]


def write_dmpc_report(folder: Path, output) -> Path:
    sc = output.loaded.scenario
    images = write_plots(folder, output)
    metrics = {k: v for k, v in output.metrics.items()}
    rows = "".join(f"<tr><th>{escape(k)}</th><td>{escape(_cell(v))}</td></tr>" for k, v in metrics.items())
    figs = "".join(f'<figure><img src="plots/{p.name}" alt="{escape(p.stem)}"></figure>' for p in images)
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{escape(sc.name)}</title>"
            f"<style>{CSS}</style></head><body><h1>{escape(sc.name)}</h1>"
            f"<p class='description'>{escape(sc.description)}</p><h2>Metrics</h2>"
            f"<table class='kv'>{rows}</table><h2>Plots</h2>{figs}"
            f"<h2>Scenario</h2><details><summary>scenario.toml</summary><pre>"
            f"{escape((folder / 'scenario.toml').read_text())}</pre></details></body></html>\n")
    path = folder / "report.html"
    path.write_text(page)
    return path


def _cell(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, (dict, list)):
        return json.dumps(value)
    if isinstance(value, str):
        return value
    return _fmt_number(value)
