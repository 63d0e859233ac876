"""The paper's Figures 2-6 for a DMPC run, and the report page.

Fig. 2 positions and tracking errors, Fig. 3 speeds and speed errors, Fig. 4 accelerations
and acceleration errors, Fig. 5 jerks Delta a, Fig. 6 inputs u; the constraint bounds as
dashed lines. Plus the optimization instants with their delays n_k. Drawn on plain
matplotlib Figures through FigureCanvasAgg (no pyplot state), like report/plots.py.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..report.style import DPI, FIGSIZE, save_figure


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
    return save_figure(fig, path)


def series_figure(path: Path, t, values, ylabel: str, bounds, title: str) -> Path:
    fig, (ax,) = _figure(1)
    _lines(ax, t, values, 1)
    _bounds(ax, *bounds)
    ax.legend(fontsize="x-small", ncol=2)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    return save_figure(fig, path)


def delays_figure(path: Path, run, T: float, title: str) -> Path:
    fig, (ax,) = _figure(1)
    k = np.array([k for k, _, _ in run.rounds])
    n = np.array([n for _, n, _ in run.rounds])
    ax.stem(k * T, n * T, basefmt=" ")
    ax.set_ylabel("delay n_k T [s]")
    ax.set_title(title, fontsize="medium")
    return save_figure(fig, path)


@dataclass
class _FileRun:
    """The parts of a DmpcRun the figures draw, rebuilt from the run folder's files."""

    time: np.ndarray  # (K+1,)
    states: np.ndarray  # (K+1, n, 3)
    desired: np.ndarray  # (K+1, n, 3)
    inputs: np.ndarray  # (K, n)
    rounds: list  # (k, n_k, ()) per optimization instant


def _read_run(run_dir: Path) -> _FileRun:
    import pyarrow.parquet as pq

    path = run_dir / "timeseries.parquet"
    columns = ("time", "vehicle", "position", "speed", "acceleration", "position_error", "speed_error",
               "acceleration_error", "control")
    data = pq.read_table(path)
    missing = [c for c in columns if c not in data.column_names]
    if missing:
        raise InputError(f"needs columns {', '.join(missing)}", source=str(path))
    n = int(pc_max(data["vehicle"])) + 1
    get = lambda c: data[c].to_numpy(zero_copy_only=False).astype(float).reshape(-1, n)  # noqa: E731
    states = np.stack([get("position"), get("speed"), get("acceleration")], axis=-1)
    errors = np.stack([get("position_error"), get("speed_error"), get("acceleration_error")], axis=-1)
    metrics = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
    rounds = [(r["k"], r["n_k"], ()) for r in metrics.get("rounds_detail", [])]
    return _FileRun(get("time")[:, 0], states, states - errors, get("control")[:-1], rounds)


def pc_max(column) -> int:
    import pyarrow.compute as pc

    return pc.max(column).as_py()


#: The figures :func:`write_plots` draws (the paper's Figs. 2-6 and the delays), with captions.
CAPTIONS = {
    "positions.png": "(a) positions of the leader L0 and followers F1..Fn; (b) errors to the desired positions "
                     "(Fig. 2).",
    "speeds.png": "(a) speeds with the speed bounds; (b) speed errors (Fig. 3).",
    "accelerations.png": "(a) accelerations with their bounds; (b) acceleration errors (Fig. 4).",
    "jerks.png": "Change of acceleration per sample with the jerk bounds (Fig. 5).",
    "inputs.png": "Applied inputs u with their bounds (Fig. 6).",
    "delays.png": "Optimization instants k_r and the delay n_k T waited after each (Algorithm 1).",
}


def write_plots(run_dir: Path) -> list[Path]:
    """Draw the DMPC run folder ``run_dir``'s figures from its files alone."""
    from ..scenario.load import parse_toml, validate

    toml = run_dir / "scenario.toml"
    sc = validate(parse_toml(toml.read_text(encoding="utf-8"), str(toml)), str(toml))
    run = _read_run(run_dir)
    b = sc.bounds
    plots = run_dir / "plots"
    plots.mkdir(exist_ok=True)
    jerk_unit = "Δa per step [m/s²]" if b.jerk_per_step else "jerk [m/s³]"
    jerk = np.diff(run.states[:, 1:, 2], axis=0) / (1.0 if b.jerk_per_step else sc.T)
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
