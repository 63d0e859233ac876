"""Junction plots (distance to the CA, speeds, CA occupancy timeline, detection statistics) and the bird's-eye
animation (GIF, and MP4 where ffmpeg is available), drawn from a run folder's files alone:
the crossing of run 0 is rebuilt from timeseries.parquet, vehicles.parquet (routes and
models), baseline.parquet (the uncoordinated baseline, if run), links.parquet (the detection's
eps_ij and flags, if it ran) and scenario.toml (geometry)."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..report.style import FIGSIZE, load_matplotlib, new_figure, save_figure
from .crossing import CrossingResult, CrossingVehicle
from .geometry import Junction, Route
from .scene import ROUTE_COLOURS


def _figure(height=FIGSIZE[1]):
    fig, (ax,) = new_figure(height, layout="constrained")
    return fig, ax


def _label(i, v) -> str:
    from ..scenario.junction import vehicle_label

    return vehicle_label(i, v.model, v.route.arm, v.route.turn)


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
    from .figures import occupancy_intervals

    fig, ax = _figure(height=max(2.5, 1.0 + 0.3 * len(res.vehicles)))
    for i, a, b, clash in occupancy_intervals(res):
        ax.barh(i, b - a, left=a, color=ROUTE_COLOURS[res.vehicles[i].route.turn],
                edgecolor="black" if clash else "none", hatch="//" if clash else None)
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


def animation(folder: Path, res, title: str) -> list[Path]:
    """Bird's-eye view of run 0 as a video (``--static``; the page plays the scene of
    :mod:`platoonlab.junction.scene`, the same frames): roads, CA, CZ circle, vehicles as
    oriented rectangles. The still parts are drawn once, each frame only the vehicles and the
    time stamp; written as MP4 where ffmpeg is on PATH, else as GIF (as the platoon's)."""
    load_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon, Rectangle

    from ..report.birdseye import write_gif, write_mp4
    from .scene import FPS, frame_indices, vehicle_corners  # noqa: I001 (the scene's frames)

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
    patches = [ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, color=ROUTE_COLOURS[v.route.turn], animated=True))
               for v in res.vehicles]
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9, animated=True)
    ax.set_title(title, fontsize=9)
    frames = frame_indices(res)
    if frames.size == 0:
        return []
    corners = [vehicle_corners(v.route, res.s[frames, 0, i], v.length).reshape(-1, 4, 2)
               for i, v in enumerate(res.vehicles)]
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    width_px, height_px = canvas.get_width_height()

    def frame(f: int) -> np.ndarray:
        canvas.restore_region(background)
        for patch, c in zip(patches, corners):
            patch.set_xy(c[f])
            ax.draw_artist(patch)
        stamp.set_text(f"t = {res.time[frames[f]]:.1f} s")
        ax.draw_artist(stamp)
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    ffmpeg = shutil.which("ffmpeg")
    mp4, gif = folder / "animation.mp4", folder / "animation.gif"
    target = mp4 if ffmpeg else gif
    tmp = target.with_name(target.stem + ".tmp" + target.suffix)
    try:
        if ffmpeg:
            write_mp4(ffmpeg, tmp, (frame(f) for f in range(frames.size)), width_px, height_px, fps=FPS)
        else:
            write_gif(tmp, (frame(f) for f in range(frames.size)), fps=FPS)
        tmp.replace(target)
    finally:
        tmp.unlink(missing_ok=True)
        fig.clear()
    (gif if ffmpeg else mp4).unlink(missing_ok=True)
    return [target]


ANIMATION_CAPTION = ("Bird's-eye view of run 0: vehicles coloured by their turn (blue straight, green right, red "
                     "left); red square: the conflicting area; dotted circle: the cooperation zone.")
#: Every file :func:`write_plots` can write under plots/, in page order, with its caption.
CAPTIONS = {
    "animation.mp4": ANIMATION_CAPTION,
    "animation.gif": ANIMATION_CAPTION,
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
                            r["v_max"], r["v_des"], r["s0"], nan_none(r["v0"]), r.get("model") or "custom")
            for r in rows]


def _read_detection(run_dir: Path):
    """(time, eps (R, E), flagged (R, E), lie start (E,)) of run 0 from links.parquet, or None."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = run_dir / "links.parquet"
    if not path.is_file() or "epsilon" not in pq.read_schema(path).names:  # a deployed run's links: ages only
        return None
    data = pq.read_table(path, columns=["run", "time", "receiver", "sender", "epsilon", "flagged", "lie_start"])
    data = data.filter(pc.equal(data["run"], 0))
    pairs = data["receiver"].to_numpy().astype(np.int64) * 100_000 + data["sender"].to_numpy()
    n_links = np.unique(pairs).size
    cube = lambda name: data[name].to_numpy().reshape(-1, n_links)  # noqa: E731 - rows are (time, link)
    return cube("time")[:, 0], cube("epsilon"), cube("flagged") > 0, cube("lie_start")[0]


@dataclass
class Crossing:
    """Run 0 of a junction run folder, as the figures draw it."""

    scenario: object  # the validated scenario.toml
    result: CrossingResult
    baseline: CrossingResult | None  # the uncoordinated baseline, if it ran
    detection: tuple | None  # (time, eps, flagged, lie start) when Algorithm 1 ran
    note: str  # " (run 0)" with several runs


def read_crossing(run_dir: Path) -> Crossing:
    from ..scenario.load import parse_toml, validate
    from .build import junction_of

    run_dir = Path(run_dir)
    toml = run_dir / "scenario.toml"
    sc = validate(parse_toml(toml.read_text(encoding="utf-8"), str(toml)), str(toml))
    junction = junction_of(sc)
    vehicles = _vehicles(run_dir, junction, 0)
    coordinated = sc.control.type == "virtual-platoon"
    res = _read_run(run_dir, "timeseries.parquet", 0, junction, vehicles, coordinated)
    base = (_read_run(run_dir, "baseline.parquet", 0, junction, vehicles, False)
            if (run_dir / "baseline.parquet").is_file() else None)
    return Crossing(sc, res, base, _read_detection(run_dir), " (run 0)" if sc.runs > 1 else "")


def write_plots(run_dir: Path, static: bool = False, page_draws: tuple[str, ...] = (),
                crossing: Crossing | None = None) -> list[Path]:
    """Draw run 0 of the junction run folder ``run_dir`` into ``run_dir/plots``: the scene the
    page animates, and the PNGs, but not those of ``page_draws`` (figures the page draws
    itself) unless ``static``, which also writes the animation as a video. ``crossing``: the
    folder's :func:`read_crossing`, when already read."""
    from ..report.scene import write_scene
    from .scene import junction_scene

    run_dir = Path(run_dir)
    crossing = read_crossing(run_dir) if crossing is None else crossing
    sc, res, note = crossing.scenario, crossing.result, crossing.note
    plots = run_dir / "plots"
    plots.mkdir(exist_ok=True)
    skip = () if static else page_draws
    written = []
    if "distance_to_ca.png" not in skip:
        written.append(distance_plot(plots / "distance_to_ca.png", res, f"{sc.name}: distance to the CA{note}"))
    if "speeds.png" not in skip:
        written.append(speed_plot(plots / "speeds.png", res, f"{sc.name}: speeds{note}"))
    if "occupancy.png" not in skip:
        written.append(occupancy_plot(plots / "occupancy.png", res, f"{sc.name}: CA occupancy{note}"))
    if crossing.baseline is not None and "occupancy_baseline.png" not in skip:
        written.append(occupancy_plot(plots / "occupancy_baseline.png", crossing.baseline,
                                      f"{sc.name}: CA occupancy without coordination{note}"))
    if crossing.detection is not None and "detection.png" not in skip:
        written.append(detection_plot(plots / "detection.png", *crossing.detection, sc.detection.delta,
                                      f"{sc.name}: collaborative detection{note}"))
    scene = junction_scene(res, f"{sc.name}: bird's-eye view{note}") if sc.animation else None
    if scene is not None:
        written.append(write_scene(plots, scene))
    else:
        (plots / "animation.json").unlink(missing_ok=True)
    if sc.animation and static:
        written += animation(plots, res, f"{sc.name}: bird's-eye view{note}")
    kept = {p.name for p in written}
    for stale in CAPTIONS:
        video = stale.startswith("animation.")
        if stale in kept or stale in skip or (video and sc.animation and not static):
            continue  # drawn now, or drawn only on request (a copy from an earlier --static is still valid)
        (plots / stale).unlink(missing_ok=True)
    return written
