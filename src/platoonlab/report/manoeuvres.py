"""The lane-by-lane bird's-eye view of a manoeuvre run (docs/manoeuvres.md): one panel per
lane, each vehicle's position relative to platoon 0's leader against time, drawn where
the vehicle's centre is in that lane; a last panel the lateral positions. One run (run 0
by default) of a :class:`platoonlab.manoeuvres.ManoeuvreResult`; a static PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.history import POS
from ..manoeuvres.lanes import lane_of
from .style import new_figure, save_figure


def birdseye_lanes(result, path: Path, run: int = 0, title: str | None = None) -> Path:
    setup = result.setup
    road = setup.road
    lanes = lane_of(result.y[:, run], road)  # (R, N)
    relative = result.states[:, run, :, POS] - result.states[:, run, :1, POS]
    fig, axes = new_figure(height=2.2 * (road.lanes + 1), nrows=road.lanes + 1)
    from matplotlib import colormaps

    colours = colormaps["tab10"](np.arange(setup.n) % 10)
    for panel, lane in enumerate(range(road.lanes - 1, -1, -1)):  # the leftmost lane on top
        ax = axes[panel]
        for i in range(setup.n):
            ax.plot(result.time, np.where(lanes[:, i] == lane, relative[:, i], np.nan), color=colours[i],
                    linewidth=1.2, label=f"vehicle {i}" if panel == 0 else None)
        ax.set_ylabel(f"lane {lane}\nr - r_0 [m]")
        span = np.nanmax(relative) - np.nanmin(relative)
        ax.set_ylim(np.nanmin(relative) - 0.05 * span, np.nanmax(relative) + 0.05 * span)  # one scale for all lanes
    for m in setup.manoeuvres:
        for ax in axes:
            ax.axvline(m.at, color="0.4", linewidth=0.8, linestyle=":")
        done = result.done[run, setup.manoeuvres.index(m)]
        if done >= 0:
            for ax in axes:
                ax.axvline(done * setup.dt, color="0.2", linewidth=0.8, linestyle="--")
    lateral = axes[-1]
    for i in range(setup.n):
        lateral.plot(result.time, result.y[:, run, i], color=colours[i], linewidth=1.2)
    lateral.set_ylabel("y [m]")
    lateral.set_xlabel("time [s]  (dotted: manoeuvre starts; dashed: completed)")
    axes[0].legend(loc="upper right", fontsize=7, ncol=min(setup.n, 6))
    kinds = ", ".join(f"{m.kind} (vehicle {m.vehicle})" for m in setup.manoeuvres) or "no manoeuvre"
    axes[0].set_title(title or f"{kinds}, run {run}, loss {setup.loss:g}")
    return save_figure(fig, path)
