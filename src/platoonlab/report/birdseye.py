"""The bird's-eye animation of a platoon run (run 0): the vehicles as boxes on the road, the
gap ahead of each follower coloured by its spacing error, and the beacon links i←j as arcs
above the road, coloured by the age of the information they carry (flagged links red).

Written as ``plots/animation.mp4`` when ffmpeg is on PATH (H.264, frames piped to it),
``plots/animation.gif`` otherwise (Pillow); the page plays either. Cheap by construction:
at most :data:`MAX_FRAMES` frames, evenly spaced in time, on a small matplotlib figure
whose still parts are drawn once and whose moving artists alone are drawn per frame: one
collection for the gaps, one for the vehicles, one for the links (matplotlib's cost is per
artist drawn, ~0.1 ms each, so 30 rectangles and arcs per frame cost more than the pixels).
"""

from __future__ import annotations

import math
import shutil
import tomllib
import warnings
from pathlib import Path

import numpy as np

from ..core.signals import signals_deferred

MAX_FRAMES = 200
FPS = 10  # frames per second of the video: 200 frames play in 20 s
FRAME_PERIOD = 0.1  # [s] of simulated time between frames when the run is short enough (real time)
FIGSIZE = (8.0, 2.6)  # [in]
DPI = 80
ROAD_HALF_WIDTH = 1.9  # [m]
CAR_HALF_WIDTH = 0.9  # [m]
MARK_SPACING = 12.0  # [m] between lane-marking dashes (they move: the platoon is seen from a moving camera)
MAX_MARKS = 64  # dashes across the view at most: a view wider than 64 x 12 m spaces them wider
FRESH, STALE, LOST, FLAGGED = "#2ca02c", "#ff7f0e", "#9a9a9a", "#d62728"


def frame_indices(n_records: int, times: np.ndarray, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Record indices of the frames: one per FRAME_PERIOD of simulated time, or fewer (evenly
    spaced, both ends included) so that there are at most ``max_frames``."""
    if n_records <= 1:
        return np.zeros(min(n_records, 1), dtype=int)
    duration = float(times[-1] - times[0])
    count = int(min(max_frames, max(2, math.floor(duration / FRAME_PERIOD + 1e-9) + 1), n_records))
    return np.unique(np.linspace(0, n_records - 1, count).round().astype(int))


def _lengths(run_dir: Path, n: int) -> tuple[np.ndarray, float]:
    """Vehicle lengths (leader first) [m] and the beacon period [s] from scenario.toml."""
    try:
        sc = tomllib.loads((run_dir / "scenario.toml").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        sc = {}
    length = sc.get("platoon", {}).get("length", 4.0)
    length = np.asarray(length if isinstance(length, list) else [length] * n, dtype=float)
    if length.size != n:
        length = np.full(n, float(length.ravel()[0]) if length.size else 4.0)
    period = sc.get("network", {}).get("period", 0.1)
    return length, float(period) if isinstance(period, (int, float)) and period > 0 else 0.1


WHITE = np.array([1.0, 1.0, 1.0, 1.0])


def _rectangles(left: np.ndarray, width: np.ndarray, bottom: float, height: float) -> np.ndarray:
    """Axis-aligned rectangles (k, 4 corners, xy) from their left edges and widths."""
    right = left + width
    xs = np.column_stack((left, right, right, left))
    ys = np.broadcast_to(np.array([bottom, bottom, bottom + height, bottom + height]), xs.shape)
    return np.stack((xs, ys), axis=-1)


def _arc(x0: float, x1: float, height: float, points: int = 24) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0.0, 1.0, points)
    return x0 + (x1 - x0) * s, ROAD_HALF_WIDTH + 0.3 + height * 4 * s * (1 - s)


def write_animation(run_dir: Path, vehicles, links, title: str, max_frames: int = MAX_FRAMES) -> list[Path]:
    """Draw run 0 of ``vehicles`` (a :class:`platoonlab.report.reduce.VehicleSeries`) and
    ``links`` (a LinkSeries, or None) into ``run_dir/plots/animation.{mp4,gif}``."""
    with signals_deferred():
        from matplotlib import colormaps
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.cm import ScalarMappable
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.colors import Normalize
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Rectangle

    run_dir = Path(run_dir)
    plots = run_dir / "plots"
    position, error = vehicles.first_run["position"], vehicles.first_run["spacing_error"]
    keys = vehicles.vehicles.astype(int)
    order = np.argsort(keys)
    keys, position, error = keys[order], position[order], error[order]
    n = keys.size
    length, period = _lengths(run_dir, int(keys.max()) + 1 if n else 1)
    length = length[keys]
    t = vehicles.times
    frames = frame_indices(t.size, t, max_frames)
    if frames.size == 0 or n == 0:
        return []

    rear = position - length[:, None]
    with warnings.catch_warnings(), np.errstate(invalid="ignore"):  # a diverged run's all-nan frames
        warnings.simplefilter("ignore", RuntimeWarning)
        extent = np.nanmax(position[:, frames], axis=0) - np.nanmin(rear[:, frames], axis=0)
    width = float(np.nanmax(extent[np.isfinite(extent)])) if np.isfinite(extent).any() else 50.0
    width = max(width, 20.0) * 1.12 + 8.0  # the whole platoon in every frame, with a margin
    # Lane marks: at most ~MAX_MARKS dashes whatever the width (a platoon that went unstable
    # spreads over 1e12 m: marks every 12 m would be an array of 27.9 GiB), the spacing doubled as needed.
    mark_spacing = MARK_SPACING * 2.0 ** max(0, math.ceil(math.log2(2 * width / (MARK_SPACING * MAX_MARKS))))
    e_max = float(np.nanmax(np.abs(error[:, frames]))) if np.isfinite(error[:, frames]).any() else 0.0
    norm = Normalize(-max(e_max, 0.05), max(e_max, 0.05))
    cmap = colormaps["RdBu"]  # red: closer than desired (e < 0), blue: farther

    fig = Figure(figsize=FIGSIZE, dpi=DPI)  # fixed axes: no layout engine re-run at every frame
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.015, 0.19, 0.885, 0.70))
    cax = fig.add_axes((0.915, 0.19, 0.014, 0.70))
    ax.set_facecolor("#e8efe6")
    ax.set_xlim(-width / 2, width / 2)
    max_span = int(keys.max() - keys.min()) if n > 1 else 1
    arc_height = lambda span: 1.0 + 1.6 * math.log2(1 + span)  # noqa: E731
    ax.set_ylim(-ROAD_HALF_WIDTH - 1.0, ROAD_HALF_WIDTH + 1.0 + arc_height(max_span))
    ax.set_yticks([])
    ax.set_xlabel("position relative to the platoon's centre [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.add_patch(Rectangle((-width, -ROAD_HALF_WIDTH), 2 * width, 2 * ROAD_HALF_WIDTH, color="#c4c4c4", zorder=0))
    marks = Line2D([], [], color="white", linewidth=1.5, zorder=1)
    ax.add_line(marks)
    # The gap ahead of each follower (face and edge in its colour, as a patch's set_color) and
    # the vehicles (the leader black), each a collection of rectangles moved every frame.
    gaps = ax.add_collection(PolyCollection([], linewidths=1.0, zorder=2), autolim=False)
    boxes = ax.add_collection(PolyCollection([], facecolors=["#334a66" if keys[k] else "#1b1b1b" for k in range(n)],
                                             edgecolors="black", linewidths=0.6, zorder=3), autolim=False)

    link_rows, arcs = [], []
    if links is not None:
        index = {int(v): k for k, v in enumerate(keys)}
        for k in links.shown:
            r, s = int(links.receivers[k]), int(links.senders[k])
            if r in index and s in index:
                link_rows.append((k, index[r], index[s], arc_height(abs(r - s))))
    if link_rows:
        arcs.append(ax.add_collection(LineCollection([], linewidths=1.0, capstyle="projecting", joinstyle="round",
                                                     zorder=2), autolim=False))
    age = links.first_run["age"] if links is not None else None
    flagged = links.first_run.get("flagged") if links is not None else None
    link_frames = None
    if links is not None and links.times.size:  # links are recorded on the same instants, but look them up
        link_frames = np.minimum(np.searchsorted(links.times, t[frames] - 1e-9), links.times.size - 1)

    sm = ScalarMappable(norm=norm, cmap=cmap)
    bar = fig.colorbar(sm, cax=cax)
    bar.set_label("spacing error [m]", fontsize=7)
    bar.ax.tick_params(labelsize=6)
    if arcs:
        handles = [Line2D([], [], color=FRESH, label=f"age ≤ {1.5 * period:g} s"),
                   Line2D([], [], color=STALE, label="older"),
                   Line2D([], [], color=LOST, linestyle=":", label=f"> {5 * period:g} s")]
        if flagged is not None:
            handles.append(Line2D([], [], color=FLAGGED, linewidth=2, label="flagged"))
        ax.legend(handles=handles, loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=6, ncol=len(handles),
                  frameon=False, title="beacon links i←j", title_fontsize=6, borderaxespad=0.2)
    stamp = ax.text(0.01, 0.96, "", transform=ax.transAxes, va="top", fontsize=8)
    ax.set_title(title, fontsize=9, loc="left")

    def draw(f):
        k = frames[f]
        x, back = position[:, k], rear[:, k]
        finite = np.isfinite(x) & np.isfinite(back)
        centre = 0.5 * (np.max(x[finite]) + np.min(back[finite])) if finite.any() else 0.0
        centre = centre if math.isfinite(centre) else 0.0
        # The dashes' phase from the centre's remainder: exact where centre / spacing is huge.
        xs = (np.arange(-MAX_MARKS // 2 - 1, MAX_MARKS // 2 + 2) * mark_spacing - math.fmod(centre, mark_spacing))
        xs = xs[np.abs(xs) <= width + mark_spacing]
        dashes = np.c_[xs, xs + 3.0 * mark_spacing / MARK_SPACING, np.full(xs.size, np.nan)].ravel()
        edge = ROAD_HALF_WIDTH - 0.25
        marks.set_data(np.r_[dashes, np.nan, dashes], np.r_[np.full(dashes.size, edge), np.nan,
                                                            np.full(dashes.size, -edge)])
        boxes.set_verts(_rectangles(back - centre, length, -CAR_HALF_WIDTH, 2 * CAR_HALF_WIDTH))
        # the gap ahead of follower i, coloured by its spacing error
        e = error[1:, k]
        colours = np.where(np.isfinite(e)[:, None], cmap(norm(np.nan_to_num(e))), WHITE)
        gaps.set_verts(_rectangles(x[1:] - centre, np.maximum(back[:-1] - x[1:], 0.0), -0.35, 0.7))
        gaps.set_facecolor(colours)
        gaps.set_edgecolor(colours)
        if arcs and link_frames is not None:
            lk = link_frames[f]
            segments, styles = [], []
            for row, ri, si, h in link_rows:
                xa, ya = _arc(x[si] - length[si] / 2 - centre, x[ri] - length[ri] / 2 - centre, h)
                segments.append(np.column_stack((xa, ya)))
                a = age[row, lk]
                if flagged is not None and flagged[row, lk] > 0.5:
                    styles.append((FLAGGED, 2.0, "-"))
                elif np.isfinite(a) and a <= 1.5 * period:
                    styles.append((FRESH, 1.0, "-"))
                elif np.isfinite(a) and a <= 5 * period:
                    styles.append((STALE, 1.0, "-"))
                else:
                    styles.append((LOST, 1.0, ":"))
            colour, linewidth, linestyle = zip(*styles)
            arcs[0].set_segments(segments)
            arcs[0].set_color(colour)  # the set_* methods: Artist.set() is slow (it parses docstrings)
            arcs[0].set_linewidth(linewidth)
            arcs[0].set_linestyle(linestyle)
        speed = vehicles.first_run["speed"][order][0, k] if "speed" in vehicles.first_run else float("nan")
        stamp.set_text(f"t = {t[k]:6.1f} s   leader {speed:5.1f} m/s")
        return []

    # The still parts (road, axes, colour bar, legend) are drawn once; each frame restores
    # them and draws only the moving artists (a tenth of a full redraw).
    moving = [marks, gaps, boxes, *arcs, stamp]
    for artist in moving:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    width_px, height_px = canvas.get_width_height()

    def frame(f) -> np.ndarray:
        canvas.restore_region(background)
        with np.errstate(invalid="ignore", over="ignore"):  # a diverged run's inf - inf: drawn as nothing
            draw(f)
        for artist in moving:
            ax.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    mp4, gif = plots / "animation.mp4", plots / "animation.gif"
    ffmpeg = shutil.which("ffmpeg")
    target = mp4 if ffmpeg else gif
    tmp = target.with_name(target.stem + ".tmp" + target.suffix)
    try:
        if ffmpeg:
            write_mp4(ffmpeg, tmp, (frame(f) for f in range(frames.size)), width_px, height_px)
        else:
            write_gif(tmp, (frame(f) for f in range(frames.size)))
        tmp.replace(target)
    finally:
        tmp.unlink(missing_ok=True)
        fig.clear()
    (gif if ffmpeg else mp4).unlink(missing_ok=True)  # a stale one (written where ffmpeg was, or was not)
    return [target]


def write_gif(path: Path, frames, fps: int = FPS) -> None:
    """A looping GIF, every frame on the first frame's palette (one quantization: fast and
    deterministic)."""
    from PIL import Image

    images, palette = [], None
    for rgb in frames:
        image = Image.fromarray(rgb, mode="RGB")
        if palette is None:
            palette = image.quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
            images.append(palette)
        else:
            images.append(image.quantize(palette=palette, dither=Image.Dither.NONE))
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0,
                   optimize=False, disposal=1)


def write_mp4(ffmpeg: str, path: Path, frames, width: int, height: int, fps: int = FPS) -> None:
    """H.264 in MP4 (yuv420p: what browsers play), frames piped to ffmpeg as raw RGB. The
    veryfast preset: 2/3 of the default's CPU time for these flat-coloured frames, at the
    same quality (constant rate factor 23) and a file no larger."""
    import subprocess

    command = [ffmpeg, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
               "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264",
               "-preset", "veryfast", "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-fflags", "+bitexact",
               "-flags:v", "+bitexact",
               "-map_metadata", "-1", "-f", "mp4", str(path)]
    process = subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for rgb in frames:
            process.stdin.write(rgb.tobytes())
        process.stdin.close()
        error = process.stderr.read().decode(errors="replace")
        if process.wait() != 0:
            raise RuntimeError(f"ffmpeg failed writing {path.name}: {error.strip()[-300:]}")
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        process.stderr.close()


ANIMATION_CAPTION = ("Bird's-eye view of run 0 (a moving camera centred on the platoon): vehicles as boxes "
                     "(the leader black, driving to the right), the gap ahead of each follower coloured "
                     "by its spacing error (red: closer than desired, blue: farther), and the beacon links i←j as arcs, "
                     "coloured by the age of the information they carry (red: flagged by the detection).")
