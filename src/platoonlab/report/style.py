"""The plot style every kind's figures share: size, resolution, grid, atomic PNG writing.

matplotlib is imported inside the functions (never at import time) and figures are drawn
through ``FigureCanvasAgg`` on plain :class:`matplotlib.figure.Figure` objects, so no
pyplot global state or interactive backend is involved.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..core.signals import signals_deferred

FIGSIZE = (9.0, 4.5)  # [in]
DPI = 110


def load_matplotlib() -> None:
    """Import matplotlib and its Agg backend with interrupts held (core/signals.py: a signal
    during a native module's initialization leaves it half-made). Every function that uses
    matplotlib calls this first; a report whose figures the page draws never imports it
    (~0.3 s of CPU, ~1 s at load 8)."""
    with signals_deferred():
        import matplotlib.backends.backend_agg  # noqa: F401


def new_figure(height: float = FIGSIZE[1], nrows: int = 1, width: float = FIGSIZE[0], layout: str | None = None):
    """A figure with ``nrows`` stacked axes sharing x, each with a light grid: (fig, [axes])."""
    load_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI, layout=layout)
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(nrows, 1, 1)]
    for i in range(2, nrows + 1):
        axes.append(fig.add_subplot(nrows, 1, i, sharex=axes[0]))
    for ax in axes:
        ax.grid(True, alpha=0.3, linewidth=0.6)
    return fig, axes


def save_figure(fig, path: Path) -> Path:
    """Write the figure as PNG atomically (temporary name, then rename) and free it."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        fig.savefig(tmp, format="png", dpi=DPI)
        os.replace(tmp, path)
    finally:
        fig.clear()
    return path


def write_bytes_atomically(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` under a temporary name, then rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path
