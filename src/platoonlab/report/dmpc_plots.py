"""The figures of Yan et al. 2020 (Figs. 2-6) for a DMPC run as PNGs, for papers and for
pages without Plotly (``run --static``; the page draws :mod:`platoonlab.report.dmpc_figures`
otherwise). The numbers come from :func:`platoonlab.report.dmpc_data.read_dmpc_series`, read
only from the run folder; run 0 is drawn; the bounds are dashed. Drawn on plain matplotlib
Figures through FigureCanvasAgg, like :mod:`platoonlab.report.plots`.
"""

from __future__ import annotations

from pathlib import Path

from .dmpc_data import CAPTIONS as _BY_STEM, MODE_NAMES, DmpcSeries, read_dmpc_series
from .style import DPI, FIGSIZE, load_matplotlib, save_figure as _save

#: PNG file name -> caption.
CAPTIONS = {f"{stem}.png": caption for stem, caption in _BY_STEM.items()}


def _figure(panels: int):
    load_matplotlib()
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


def write_dmpc_plots(run_dir: Path, series: DmpcSeries | None = None) -> list[Path]:
    """Write the DMPC figures of a run folder; returns the PNG paths (CAPTIONS names them)."""
    run_dir = Path(run_dir)
    s = read_dmpc_series(run_dir) if series is None else series
    plots = run_dir / "plots"
    plots.mkdir(exist_ok=True)
    t, paths = s.time, []

    for panel in s.states:
        fig, (ax, ax_e) = _figure(2)
        _lines(ax, t, panel.values, 0)
        if panel.bounds is not None:
            _bounds(ax, *panel.bounds)
        _lines(ax_e, t, panel.error, 1)
        ax.set_ylabel(f"{panel.label} [{panel.unit}]")
        ax_e.set_ylabel(f"{panel.label} error [{panel.unit}]")
        ax.legend(fontsize="x-small", ncol=2)
        ax_e.legend(fontsize="x-small", ncol=2)
        ax.set_title("(a)", fontsize="small")
        ax_e.set_title("(b)", fontsize="small")
        fig.suptitle(f"{s.name}: {panel.title}", fontsize="medium")
        paths.append(_save(fig, plots / f"{panel.stem}.png"))

    fig, (ax,) = _figure(1)
    _lines(ax, s.jerk_time, s.jerk, 1)
    _bounds(ax, *s.jerk_bounds)
    ax.set_ylabel("Δa per period [m/s²]" if s.jerk_per_step else "jerk [m/s³]")
    ax.legend(fontsize="x-small", ncol=2)
    ax.set_title(f"{s.name}: jerks (Fig. 5)", fontsize="medium")
    paths.append(_save(fig, plots / "dmpc_jerks.png"))

    fig, (ax,) = _figure(1)
    _lines(ax, t, s.control, 1)
    _bounds(ax, *s.control_bounds)
    ax.set_ylabel("u [m/s²]")
    ax.legend(fontsize="x-small", ncol=2)
    ax.set_title(f"{s.name}: inputs (Fig. 6)", fontsize="medium")
    paths.append(_save(fig, plots / "dmpc_inputs.png"))

    fig, (ax,) = _figure(1)
    for i, j, lt, age in s.links:
        ax.plot(lt, age, linewidth=0.7, color=f"C{i % 10}", alpha=0.6, label=f"{i}←{j}")
    if s.wait is not None:
        markers, stems, base = ax.stem(s.wait_start, s.wait, linefmt="k-", markerfmt="ko", basefmt=" ",
                                       label="n_k T")
        markers.set_markersize(3)
    ax.set_ylabel("age, n_k T [s]")
    ax.legend(fontsize="x-small", ncol=4)
    ax.set_title(f"{s.name}: information ages and waits", fontsize="medium")
    paths.append(_save(fig, plots / "dmpc_delays.png"))

    if s.modes is not None:
        fig, (ax,) = _figure(1)
        followers = s.n - 1
        for c in range(followers):
            i = c + 1
            ax.step(t, s.modes[:, c] + 0.08 * (i - followers / 2), where="post", linewidth=1.0,
                    color=f"C{i % 10}", label=f"F{i}")
        ax.set_yticks(range(len(MODE_NAMES)), MODE_NAMES)
        ax.legend(fontsize="x-small", ncol=5)
        ax.set_title(f"{s.name}: DMPC modes", fontsize="medium")
        paths.append(_save(fig, plots / "dmpc_modes.png"))
    return paths
