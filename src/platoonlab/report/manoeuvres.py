"""The lane-by-lane bird's-eye view of a manoeuvre run (docs/manoeuvres.md): one panel per
lane, each vehicle's position relative to platoon 0's leader against time, drawn where
the vehicle's centre is in that lane; a last panel the lateral positions. A static PNG,
drawn from arrays (one run) or from a run folder's files alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .style import load_matplotlib, new_figure, save_figure


def birdseye_lanes(time, position, y, lanes: int, lane_width: float, path: Path, title: str = "",
                   starts=(), ends=()) -> Path:
    """time (R,) [s]; position, y (R, N) [m] of one run; ``starts``/``ends``: instants to mark [s]."""
    load_matplotlib()
    from matplotlib import colormaps

    n = position.shape[1]
    lane_of = np.rint(y / lane_width).astype(np.int64)
    relative = position - position[:, :1]
    fig, axes = new_figure(height=2.2 * (lanes + 1), nrows=lanes + 1)
    colours = colormaps["tab10"](np.arange(n) % 10)
    span = float(np.nanmax(relative) - np.nanmin(relative)) or 1.0
    for panel, lane in enumerate(range(lanes - 1, -1, -1)):  # the leftmost lane on top
        ax = axes[panel]
        for i in range(n):
            ax.plot(time, np.where(lane_of[:, i] == lane, relative[:, i], np.nan), color=colours[i], linewidth=1.2,
                    label=f"vehicle {i}" if panel == 0 else None)
        ax.set_ylabel(f"lane {lane}\nr - r_0 [m]")
        ax.set_ylim(np.nanmin(relative) - 0.05 * span, np.nanmax(relative) + 0.05 * span)  # one scale for all lanes
    for ax in axes:
        for t in starts:
            ax.axvline(t, color="0.4", linewidth=0.8, linestyle=":")
        for t in ends:
            ax.axvline(t, color="0.2", linewidth=0.8, linestyle="--")
    for i in range(n):
        axes[-1].plot(time, y[:, i], color=colours[i], linewidth=1.2)
    axes[-1].set_ylabel("y [m]")
    axes[-1].set_xlabel("time [s]  (dotted: the manoeuvre starts; dashed: it ends)")
    axes[0].legend(loc="upper right", fontsize=7, ncol=min(n, 6))
    axes[0].set_title(title)
    return save_figure(fig, path)


def birdseye_lanes_from_folder(run_dir: Path, path: Path) -> Path:
    """Run 0 of a manoeuvre run folder: timeseries.parquet, metrics.json, scenario.toml."""
    import tomllib

    import pyarrow.parquet as pq

    table = pq.read_table(run_dir / "timeseries.parquet", columns=["run", "time", "vehicle", "position", "y", "phase"],
                          filters=[("run", "==", 0)])
    time = np.unique(table["time"].to_numpy())
    n = int(table["vehicle"].to_numpy().max()) + 1
    position = table["position"].to_numpy().reshape(time.size, n)
    y = table["y"].to_numpy().reshape(time.size, n)
    scenario = tomllib.loads((run_dir / "scenario.toml").read_text(encoding="utf-8"))
    road = scenario.get("road", {})
    starts = [m["at"] for m in scenario.get("manoeuvres", [])]
    # Completed: the instant every machine is idle again after the start (the recorded phases).
    phase = table["phase"].to_numpy().reshape(time.size, n)
    ends = []
    for t0 in starts:
        busy = np.flatnonzero((time >= t0) & phase.any(axis=1))
        if busy.size:
            ends.append(float(time[min(busy[-1] + 1, time.size - 1)]))
    title = f"{scenario.get('name', '')}, run 0"
    return birdseye_lanes(time, position, y, int(road.get("lanes", 2)), float(road.get("lane_width", 3.5)), path,
                          title, starts, ends)
