"""Junction plots (distance to the CA, speeds, CA occupancy timeline, detection statistics) and the bird's-eye
animation (GIF, and MP4 where ffmpeg is available), drawn from a run folder's files alone:
the crossing of run 0 is rebuilt from timeseries.parquet, vehicles.parquet (routes and
models), baseline.parquet (the uncoordinated baseline, if run), links.parquet (the detection's
eps_ij and flags, if it ran) and scenario.toml (geometry)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..report.style import FIGSIZE, new_figure, save_figure
from .crossing import CrossingResult, CrossingVehicle
from .geometry import Junction, Route, conflict_table
from .metrics import occupancy

ROUTE_COLOURS = {"straight": "#1f77b4", "right": "#2ca02c", "left": "#d62728"}


def _figure(height=FIGSIZE[1]):
    fig, (ax,) = new_figure(height, layout="constrained")
    return fig, ax


def _label(i, v) -> str:
    return f"{i} {v.route.name}"


def distance_plot(path: Path, res, title: str) -> Path:
    fig, ax = _figure()
    inside = max(v.route.inside for v in res.vehicles)
    ax.axhspan(-inside, 0.0, color="#d62728", alpha=0.12, linewidth=0, label="conflicting area")
    ax.axhline(res.junction.cz_radius, color="0.5", linestyle=":", linewidth=0.9, label="cooperation zone")
    for i, v in enumerate(res.vehicles):
        ax.plot(res.time, res.p[:, 0, i], linewidth=1.0, label=_label(i, v))
    ax.set_ylim(-60, res.junction.cz_radius + 40)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to the CA p [m]")
    ax.set_title(title, fontsize="medium")
    ax.legend(fontsize="x-small", ncol=2 if len(res.vehicles) > 8 else 1, loc="upper right")
    return save_figure(fig, path)


def speed_plot(path: Path, res, title: str) -> Path:
    fig, ax = _figure()
    for i, v in enumerate(res.vehicles):
        ax.plot(res.time, res.v[:, 0, i], linewidth=1.0, label=_label(i, v))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title(title, fontsize="medium")
    ax.legend(fontsize="x-small", ncol=2 if len(res.vehicles) > 8 else 1)
    return save_figure(fig, path)


def occupancy_plot(path: Path, res, title: str) -> Path:
    occ = occupancy(res)[0]
    table = conflict_table([v.route for v in res.vehicles])
    fig, ax = _figure(height=max(2.5, 1.0 + 0.3 * len(res.vehicles)))
    for i, v in enumerate(res.vehicles):
        a, b = occ[i]
        if np.isnan(a):
            continue
        b = res.time[-1] if np.isnan(b) else b
        clash = any(table[i, k] and not np.isnan(occ[k, 0]) and occ[k, 0] < b and a < (
            res.time[-1] if np.isnan(occ[k, 1]) else occ[k, 1]) for k in range(len(res.vehicles)) if k != i)
        ax.barh(i, b - a, left=a, color=ROUTE_COLOURS[v.route.turn], edgecolor="black" if clash else "none",
                hatch="//" if clash else None)
    ax.set_yticks(range(len(res.vehicles)), [_label(i, v) for i, v in enumerate(res.vehicles)], fontsize="small")
    ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    ax.set_title(title + " (hatched: overlaps a conflicting vehicle)", fontsize="medium")
    return save_figure(fig, path)


def detection_plot(path: Path, t: np.ndarray, epsilon: np.ndarray, flagged_all: np.ndarray, start: np.ndarray,
                   delta: float, title: str) -> Path:
    """eps_ij (R, E) of run 0 on every link while both ends are members (red: the sender
    lies from ``start`` (E,), inf: honest), the threshold delta, the lies' start and the
    instants a link is first flagged."""
    fig, ax = _figure()
    floor = 1e-3  # eps reaches 0 in the settled formation; a log axis needs a floor [m]
    for e in range(epsilon.shape[1]):
        eps = epsilon[:, e]
        if not np.isfinite(eps).any():
            continue
        lying = np.isfinite(start[e])
        ax.plot(t, np.maximum(eps, floor), linewidth=1.0 if lying else 0.6, color="#d62728" if lying else "0.55",
                alpha=1.0 if lying else 0.6)
        flagged = flagged_all[:, e]
        if flagged.any():
            k = np.argmax(flagged)
            ax.plot(t[k], max(eps[k], floor), "kx", markersize=6)
    for s0 in np.unique(start[np.isfinite(start)]):
        ax.axvline(s0, color="#d62728", linestyle=":", linewidth=0.9)
    ax.axhline(delta, color="black", linestyle="--", linewidth=0.9)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("eps_ij [m]")
    ax.set_title(title + " (red: lying sender; dashed: delta; x: flagged)", fontsize="medium")
    return save_figure(fig, path)


def animation(folder: Path, res, title: str, fps: int = 8) -> list[Path]:
    """Bird's-eye view of run 0: roads, CA, CZ circle, vehicles as oriented rectangles."""
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon, Rectangle

    j = res.junction
    fig = Figure(figsize=(5, 5), dpi=72)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    view = min(j.arm_length, j.cz_radius + 30)
    ax.set_xlim(-view, view)
    ax.set_ylim(-view, view)
    ax.set_aspect("equal")
    ax.set_facecolor("#e8efe6")
    w = j.lane_width
    ax.add_patch(Rectangle((-j.arm_length, -w), 2 * j.arm_length, 2 * w, color="#bbbbbb"))
    ax.add_patch(Rectangle((-w, -j.arm_length), 2 * w, 2 * j.arm_length, color="#bbbbbb"))
    ax.add_patch(Rectangle((-j.h, -j.h), j.ca_size, j.ca_size, color="#f4a6a6"))
    ax.add_patch(Circle((0, 0), j.cz_radius, fill=False, linestyle=":", color="0.4"))
    patches = [ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, color=ROUTE_COLOURS[v.route.turn]))
               for v in res.vehicles]
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    ax.set_title(title, fontsize=9)
    # Only the interesting part: from shortly before the CZ to shortly after the last exit.
    occ = occupancy(res)[0]
    in_cz = np.flatnonzero((res.p[:, 0] <= j.cz_radius).any(axis=1))
    t0 = res.time[in_cz[0]] - 2.0 if in_cz.size else res.time[0]
    t1 = np.nanmax(occ[:, 1]) + 4.0 if np.isfinite(occ[:, 1]).any() else res.time[-1]
    step = max(1, int(round(1.0 / fps / np.diff(res.time[:2])[0]))) if res.time.size > 1 else 1
    frames = [k for k in range(0, res.time.size, step) if t0 <= res.time[k] <= t1]

    def draw(k):
        for i, (veh, patch) in enumerate(zip(res.vehicles, patches)):
            s = res.s[k, 0, i]
            front, back = veh.route.point(np.array([s, s - veh.length]))
            d = front - back
            n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-12) * 0.9
            patch.set_xy([back - n, front - n, front + n, back + n])
        stamp.set_text(f"t = {res.time[k]:.1f} s")
        return patches

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    written = []
    gif = folder / "animation.gif"
    anim.save(gif, writer=PillowWriter(fps=fps))
    written.append(gif)
    if shutil.which("ffmpeg"):
        mp4 = folder / "animation.mp4"
        anim.save(mp4, writer=FFMpegWriter(fps=fps))
        written.append(mp4)
    return written


#: Every file :func:`write_plots` can write under plots/, in page order, with its caption.
CAPTIONS = {
    "animation.gif": "Bird's-eye view: vehicles coloured by turn (blue straight, green right, red left); "
                     "red square: conflicting area; dotted circle: cooperation zone.",
    "distance_to_ca.png": "Distance of each vehicle to the conflicting area (negative: inside or past it).",
    "speeds.png": "Speed of each vehicle.",
    "occupancy.png": "When each vehicle occupies the conflicting area; hatched: overlaps a conflicting vehicle.",
    "occupancy_baseline.png": "The same without coordination (each vehicle at its own cruise speed).",
    "detection.png": "Collaborative detection (Algorithm 1) on the virtual platoon: eps_ij of every link while "
                     "both ends are members (red: the sender lies; dotted: the lie starts; dashed: the threshold "
                     "delta; x: first flagged).",
}


def _read_run(run_dir: Path, table: str, run: int, junction: Junction, vehicles: list[CrossingVehicle],
              coordinated: bool) -> CrossingResult:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = run_dir / table
    data = pq.read_table(path)
    needed = {"run", "time", "vehicle", "position", "speed", "control", "rank"}
    if not needed <= set(data.column_names):
        raise InputError(f"needs columns {', '.join(sorted(needed - set(data.column_names)))}", source=str(path))
    data = data.filter(pc.equal(data["run"], run))
    n = len(vehicles)
    cube = lambda name: data[name].to_numpy().reshape(-1, 1, n)  # noqa: E731 - rows are (time, vehicle)
    time = data["time"].to_numpy()[::n]
    return CrossingResult(time, cube("position").astype(float), cube("speed").astype(float),
                          cube("control").astype(float), cube("rank").astype(int), vehicles, junction, coordinated)


def _vehicles(run_dir: Path, junction: Junction, run: int) -> list[CrossingVehicle]:
    import pyarrow.parquet as pq

    path = run_dir / "vehicles.parquet"
    rows = [r for r in pq.read_table(path).to_pylist() if r["run"] == run]
    if not rows:
        raise InputError(f"no vehicles of run {run}", source=str(path))
    rows.sort(key=lambda r: r["vehicle"])
    nan_none = lambda x: None if x is None or x != x else x  # noqa: E731
    return [CrossingVehicle(Route(junction, r["arm"], r["turn"]), r["mass"], r["length"], r["a_min"], r["a_max"],
                            r["v_max"], r["v_des"], r["s0"], nan_none(r["v0"])) for r in rows]


def _read_detection(run_dir: Path):
    """(time, eps (R, E), flagged (R, E), lie start (E,)) of run 0 from links.parquet, or None."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = run_dir / "links.parquet"
    if not path.is_file():
        return None
    data = pq.read_table(path, columns=["run", "time", "receiver", "sender", "epsilon", "flagged", "lie_start"])
    data = data.filter(pc.equal(data["run"], 0))
    pairs = data["receiver"].to_numpy().astype(np.int64) * 100_000 + data["sender"].to_numpy()
    n_links = np.unique(pairs).size
    cube = lambda name: data[name].to_numpy().reshape(-1, n_links)  # noqa: E731 - rows are (time, link)
    return cube("time")[:, 0], cube("epsilon"), cube("flagged") > 0, cube("lie_start")[0]


def write_plots(run_dir: Path) -> list[Path]:
    """Draw run 0 of the junction run folder ``run_dir`` into ``run_dir/plots``."""
    from ..scenario.load import parse_toml, validate

    run_dir = Path(run_dir)
    toml = run_dir / "scenario.toml"
    sc = validate(parse_toml(toml.read_text(encoding="utf-8"), str(toml)), str(toml))
    from .build import junction_of

    junction = junction_of(sc)
    vehicles = _vehicles(run_dir, junction, 0)
    coordinated = sc.control.type == "virtual-platoon"
    res = _read_run(run_dir, "timeseries.parquet", 0, junction, vehicles, coordinated)
    plots = run_dir / "plots"
    plots.mkdir(exist_ok=True)
    note = " (run 0)" if sc.runs > 1 else ""
    written = [distance_plot(plots / "distance_to_ca.png", res, f"{sc.name}: distance to the CA{note}"),
               speed_plot(plots / "speeds.png", res, f"{sc.name}: speeds{note}"),
               occupancy_plot(plots / "occupancy.png", res, f"{sc.name}: CA occupancy{note}")]
    if (run_dir / "baseline.parquet").is_file():
        base = _read_run(run_dir, "baseline.parquet", 0, junction, vehicles, False)
        written.append(occupancy_plot(plots / "occupancy_baseline.png", base,
                                      f"{sc.name}: CA occupancy without coordination{note}"))
    detection = _read_detection(run_dir)
    if detection is not None:
        written.append(detection_plot(plots / "detection.png", *detection, sc.detection.delta,
                                      f"{sc.name}: collaborative detection{note}"))
    if sc.animation:
        written += animation(plots, res, f"{sc.name}: bird's-eye view{note}")
    kept = {p.name for p in written}
    for stale in CAPTIONS:
        if stale not in kept:
            (plots / stale).unlink(missing_ok=True)
    return written
