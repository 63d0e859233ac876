"""The figures of Yan et al. 2020 (Figs. 2-6) for a DMPC run, read only from its run folder.

Reads timeseries.parquet (run, time, vehicle, position, speed, acceleration, control,
speed_error and the DMPC's vehicle-record columns dmpc_mode, dmpc_n_k), links.parquet
(run, time, receiver, sender, age) and scenario.toml (bounds, period, lengths, spacing),
and writes PNGs into ``run_dir/plots/``. Run 0 is drawn; the bounds are dashed. Drawn on
plain matplotlib Figures through FigureCanvasAgg, like :mod:`platoonlab.report.plots`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from .style import DPI, FIGSIZE, save_figure as _save

CAPTIONS = {
    "dmpc_positions.png": "Positions (a) and tracking errors p_i - p_0 + d_i (b) of the vehicles (Yan 2020, Fig. 2).",
    "dmpc_speeds.png": "Speeds with the bounds [v_min, v_max] (a) and speed errors v_i - v_0 (b) (Fig. 3).",
    "dmpc_accelerations.png": "Accelerations with the bounds [a_min, a_max] (a) and errors a_i - a_0 (b) (Fig. 4).",
    "dmpc_jerks.png": "Jerks Delta a = a(k+1) - a(k) on the optimization grid T, with their bounds (Fig. 5).",
    "dmpc_inputs.png": "Commands u of the followers with the input bounds [u_min, u_max] (Fig. 6).",
    "dmpc_delays.png": "Information age of every link (lines) and, at each optimization round's start, the wait "
                       "n_k T the waiting mechanism chose (stems).",
    "dmpc_modes.png": "DMPC mode of each follower: 0 solved, 1 terminal law, 2 shifted plan, 3 terminal law "
                      "(fallback), 4 stored plan, 5 relaxed (no terminal constraint).",
}


def _figure(panels: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # Fixed margins, not layout="constrained": its tight-bbox passes over every tick label were
    # 36 % of the drawing (cProfile of dmpc-paper's 7 figures: 4.4 of 12.2 s).
    fig = Figure(figsize=(FIGSIZE[0], FIGSIZE[1] * (0.75 if panels == 2 else 1.0)), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, panels, squeeze=False)[0]
    fig.subplots_adjust(left=0.08 if panels == 2 else 0.09, right=0.98, bottom=0.14 if panels == 2 else 0.11,
                        top=0.86 if panels == 2 else 0.92, wspace=0.25)
    for ax in axes:
        ax.grid(True, alpha=0.3, linewidth=0.6)
        ax.set_xlabel("time [s]")
    return fig, axes


def _lines(ax, t, values, first: int, step: bool = False):
    for c in range(values.shape[1]):
        label = "L0" if first + c == 0 else f"F{first + c}"
        draw = ax.step if step else ax.plot
        kwargs = {"where": "post"} if step else {}
        draw(t, values[:, c], linewidth=1.0, label=label, color=f"C{(first + c) % 10}", **kwargs)


def _bounds(ax, lo, hi):
    ax.axhline(lo, color="0.3", linestyle="--", linewidth=0.9, label="bounds")
    ax.axhline(hi, color="0.3", linestyle="--", linewidth=0.9)


def _per_vehicle(value, n: int) -> np.ndarray:
    return np.asarray(value if isinstance(value, list) else [value] * n, dtype=float)


def _read(run_dir: Path):
    import pyarrow.parquet as pq

    scenario = tomllib.loads((run_dir / "scenario.toml").read_text())
    # Run 0 only: the filter skips the row groups of other runs (rows are grouped by run), so
    # memory does not grow with the number of runs.
    table = pq.read_table(run_dir / "timeseries.parquet", filters=[("run", "==", 0)])
    run = table.column("run").to_numpy()
    keep = run == 0
    n = int(scenario["platoon"]["followers"]) + 1
    cols = {}
    for name in table.column_names:
        cols[name] = table.column(name).to_numpy(zero_copy_only=False)[keep].astype(float)  # nulls: nan
    R = cols["time"].size // n  # rows are ordered (run, time, vehicle)
    grid = {name: v.reshape(R, n) for name, v in cols.items()}
    return scenario, grid, n


def write_dmpc_plots(run_dir: Path) -> list[Path]:
    """Write the DMPC figures of a run folder; returns the PNG paths (CAPTIONS names them)."""
    import pyarrow.parquet as pq

    run_dir = Path(run_dir)
    sc, g, n = _read(run_dir)
    ctl, plat = sc["controller"], sc["platoon"]
    plots = run_dir / "plots"
    plots.mkdir(exist_ok=True)
    t = g["time"][:, 0]
    name = sc.get("name", run_dir.name)
    length = _per_vehicle(plat.get("length", 4.0), n)
    offset = np.concatenate([[0.0], np.cumsum(length[:-1] + sc["spacing"]["distance"])])  # d_i
    paths = []

    def states(file, column, label, unit, bounds, title, error):
        fig, (ax, ax_e) = _figure(2)
        _lines(ax, t, g[column], 0)
        if bounds is not None:
            _bounds(ax, *bounds)
        _lines(ax_e, t, error, 1)
        ax.set_ylabel(f"{label} [{unit}]")
        ax_e.set_ylabel(f"{label} error [{unit}]")
        ax.legend(fontsize="x-small", ncol=2)
        ax_e.legend(fontsize="x-small", ncol=2)
        ax.set_title("(a)", fontsize="small")
        ax_e.set_title("(b)", fontsize="small")
        fig.suptitle(f"{name}: {title}", fontsize="medium")
        paths.append(_save(fig, plots / file))

    pos_err = g["position"][:, 1:] - g["position"][:, :1] + offset[1:]
    states("dmpc_positions.png", "position", "position", "m", None, "positions (Fig. 2)", pos_err)
    states("dmpc_speeds.png", "speed", "speed", "m/s", ctl.get("speed"), "speeds (Fig. 3)", g["speed_error"][:, 1:])
    states("dmpc_accelerations.png", "acceleration", "acceleration", "m/s²", ctl.get("accel"), "accelerations (Fig. 4)",
           g["acceleration"][:, 1:] - g["acceleration"][:, :1])

    period = float(ctl["period"])
    on_grid = np.isclose(np.mod(t / period + 0.5, 1.0), 0.5, atol=1e-6)
    ta, acc = t[on_grid], g["acceleration"][on_grid][:, 1:]
    per_step = ctl.get("jerk_per_step", True)
    jerk = np.diff(acc, axis=0) / (1.0 if per_step else period)
    fig, (ax,) = _figure(1)
    _lines(ax, ta[1:], jerk, 1)
    _bounds(ax, *ctl.get("jerk", [-3.0, 3.0]))
    ax.set_ylabel("Δa per period [m/s²]" if per_step else "jerk [m/s³]")
    ax.legend(fontsize="x-small", ncol=2)
    ax.set_title(f"{name}: jerks (Fig. 5)", fontsize="medium")
    paths.append(_save(fig, plots / "dmpc_jerks.png"))

    fig, (ax,) = _figure(1)
    _lines(ax, t, g["control"][:, 1:], 1)
    u_min, u_max = _per_vehicle(plat.get("u_min", -8.0), n), _per_vehicle(plat.get("u_max", 2.5), n)
    _bounds(ax, u_min[1:].min(), u_max[1:].max())
    ax.set_ylabel("u [m/s²]")
    ax.legend(fontsize="x-small", ncol=2)
    ax.set_title(f"{name}: inputs (Fig. 6)", fontsize="medium")
    paths.append(_save(fig, plots / "dmpc_inputs.png"))

    fig, (ax,) = _figure(1)
    links = pq.read_table(run_dir / "links.parquet", filters=[("run", "==", 0)])
    lr = links.column("run").to_numpy() == 0
    lt = links.column("time").to_numpy()[lr]
    rec, snd = links.column("receiver").to_numpy()[lr], links.column("sender").to_numpy()[lr]
    age = links.column("age").to_numpy()[lr]
    for i, j in sorted(set(zip(rec.tolist(), snd.tolist()))):
        pick = (rec == i) & (snd == j)
        ax.plot(lt[pick], age[pick], linewidth=0.7, color=f"C{i % 10}", alpha=0.6, label=f"{i}←{j}")
    if "dmpc_n_k" in g:
        n_k = g["dmpc_n_k"][:, 1]
        at = np.isfinite(n_k)
        start = t[at] - (1 + n_k[at]) * period  # the round that ended at t started here
        markers, stems, base = ax.stem(start, n_k[at] * period, linefmt="k-", markerfmt="ko", basefmt=" ",
                                       label="n_k T")
        markers.set_markersize(3)
    ax.set_ylabel("age, n_k T [s]")
    ax.legend(fontsize="x-small", ncol=4)
    ax.set_title(f"{name}: information ages and waits", fontsize="medium")
    paths.append(_save(fig, plots / "dmpc_delays.png"))

    if "dmpc_mode" in g:
        fig, (ax,) = _figure(1)
        for i in range(1, n):
            ax.step(t, g["dmpc_mode"][:, i] + 0.08 * (i - (n - 1) / 2), where="post", linewidth=1.0,
                    color=f"C{i % 10}", label=f"F{i}")
        ax.set_yticks(range(6), ["solved", "terminal", "shifted", "law (fb)", "stored", "relaxed"])
        ax.legend(fontsize="x-small", ncol=5)
        ax.set_title(f"{name}: DMPC modes", fontsize="medium")
        paths.append(_save(fig, plots / "dmpc_modes.png"))
    return paths
