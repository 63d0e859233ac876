"""The lane-by-lane bird's-eye view of a manoeuvre run (docs/manoeuvres.md): one panel per
lane, each vehicle's position relative to platoon 0's leader against time, drawn where
the vehicle's centre is in that lane; a last panel the lateral positions. Drawn by the page
(a Plotly specification in plots/figures.json, :func:`lanes_figure`) and, with ``--static``
or without Plotly, as a PNG (:func:`birdseye_lanes`), both from a run folder's files alone
(:func:`lanes_of_folder`) or from arrays (one run)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import interactive as ix


@dataclass
class Lanes:
    """Run 0 of a manoeuvre run: time (R,) [s]; position, y (R, N) [m]; the road; the
    instants the manoeuvres start and end [s]."""

    time: np.ndarray
    position: np.ndarray
    y: np.ndarray
    lanes: int
    lane_width: float
    title: str = ""
    starts: list = field(default_factory=list)
    ends: list = field(default_factory=list)

    def lane_of(self) -> np.ndarray:
        return np.rint(self.y / self.lane_width).astype(np.int64)

    def relative(self) -> np.ndarray:
        return self.position - self.position[:, :1]


def birdseye_lanes(time, position, y, lanes: int, lane_width: float, path: Path, title: str = "",
                   starts=(), ends=()) -> Path:
    """time (R,) [s]; position, y (R, N) [m] of one run; ``starts``/``ends``: instants to mark [s]."""
    from .style import load_matplotlib, new_figure, save_figure

    load_matplotlib()
    from matplotlib import colormaps

    run = Lanes(time, position, y, lanes, lane_width, title, list(starts), list(ends))
    n = position.shape[1]
    lane_of, relative = run.lane_of(), run.relative()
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


def lanes_figure(run: Lanes, name: str, png: str, caption: str = "") -> dict:
    """The same panels as :func:`birdseye_lanes`, as a Plotly specification the page draws:
    a vehicle's legend entry hides or shows it in every panel."""
    n = run.position.shape[1]
    lane_of, relative = run.lane_of(), run.relative()
    grid = ix.PageGrid(run.time)
    panels = run.lanes + 1
    gap = 0.04
    height = (1 - gap * (panels - 1)) / panels
    lay = ix.layout(run.title, "time [s]  (dotted: the manoeuvre starts; dashed: it ends)", "",
                    height=170 * panels + 90)
    low, high = float(np.nanmin(relative)), float(np.nanmax(relative))
    span = (high - low) or 1.0
    data = []
    for panel in range(panels):
        axis = "" if panel == 0 else str(panel + 1)
        top = 1 - panel * (height + gap)
        lane = run.lanes - 1 - panel  # the leftmost lane on top; the last panel: lateral positions
        title = f"lane {lane}<br>r − r₀ [m]" if lane >= 0 else "y [m]"
        lay[f"yaxis{axis}"] = {"title": {"text": title}, "domain": [top - height, top], "gridcolor": "#eee",
                               "zeroline": False, "anchor": "x"}
        if lane >= 0:  # one scale for all lanes
            lay[f"yaxis{axis}"]["range"] = [low - 0.05 * span, high + 0.05 * span]
        for i in range(n):
            y = np.where(lane_of[:, i] == lane, relative[:, i], np.nan) if lane >= 0 else run.y[:, i]
            data.append(ix.line(grid, y, f"vehicle {i}", ix.TAB10[i % len(ix.TAB10)], width=1.2, group=f"v{i}",
                                showlegend=panel == 0, unit="m", yaxis=f"y{axis}"))
    lay["xaxis"]["anchor"] = f"y{panels}"  # the time axis under the lowest panel
    lay["shapes"] = [{"type": "line", "xref": "x", "yref": "paper", "x0": float(t), "x1": float(t), "y0": 0, "y1": 1,
                      "line": {"color": colour, "width": 1, "dash": dash}}
                     for times, colour, dash in ((run.starts, "#666", "dot"), (run.ends, "#333", "dash")) for t in times]
    return ix.spec(name, caption, data, lay, png=png, grid=grid)


def lanes_of_folder(run_dir: Path) -> Lanes:
    """Run 0 of a manoeuvre run folder: timeseries.parquet, scenario.toml."""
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
    return Lanes(time, position, y, int(road.get("lanes", 2)), float(road.get("lane_width", 3.5)),
                 f"{scenario.get('name', '')}, run 0", starts, ends)


def birdseye_lanes_from_folder(run_dir: Path, path: Path) -> Path:
    """The PNG of run 0 of a manoeuvre run folder."""
    run = lanes_of_folder(run_dir)
    return birdseye_lanes(run.time, run.position, run.y, run.lanes, run.lane_width, path, run.title, run.starts,
                          run.ends)


def write_lane_plots(run_dir: Path, png: str, caption: str, static: bool = False, interactive: bool = True) -> list:
    """plots/figures.json with the lane figure the page draws; its PNG only with ``static``
    or when the page cannot draw (no Plotly). A matplotlib PNG took ~1.3-4.5 s of a report."""
    run_dir = Path(run_dir)
    run = lanes_of_folder(run_dir)
    written = [ix.write_figures(run_dir / "plots", [lanes_figure(run, Path(png).stem, f"plots/{png}", caption)])]
    if static or not interactive:
        written.append(birdseye_lanes(run.time, run.position, run.y, run.lanes, run.lane_width,
                                      run_dir / "plots" / png, run.title, run.starts, run.ends))
    return written


def lane_figures(run_dir: Path, png: str, caption: str) -> list:
    """The page's figures: the lane figure of figures.json (its PNG linked when written), or
    the PNG alone (a folder from before figures.json)."""
    from .page import Figure
    from .platoon import interactive_figures

    run_dir = Path(run_dir)
    out = interactive_figures(run_dir)
    if (run_dir / "plots" / png).is_file() and not any(f.stem == Path(png).stem for f in out):
        out.append(Figure(f"plots/{png}", caption))
    return out
