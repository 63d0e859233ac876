"""Junction plots (distance to the CA, speeds, CA occupancy timeline, detection statistics),
the bird's-eye animation (GIF, and MP4 where ffmpeg is available) and the report page."""

from __future__ import annotations

import shutil
from html import escape
from pathlib import Path

import numpy as np

from ..report.html import CSS, _fmt_number
from ..report.plots import DPI, FIGSIZE, _save
from .geometry import conflict_table
from .metrics import liar_starts, occupancy

ROUTE_COLOURS = {"straight": "#1f77b4", "right": "#2ca02c", "left": "#d62728"}


def _figure(height=FIGSIZE[1]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(FIGSIZE[0], height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.grid(True, alpha=0.3, linewidth=0.6)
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
    return _save(fig, path)


def speed_plot(path: Path, res, title: str) -> Path:
    fig, ax = _figure()
    for i, v in enumerate(res.vehicles):
        ax.plot(res.time, res.v[:, 0, i], linewidth=1.0, label=_label(i, v))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title(title, fontsize="medium")
    ax.legend(fontsize="x-small", ncol=2 if len(res.vehicles) > 8 else 1)
    return _save(fig, path)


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
    return _save(fig, path)


def detection_plot(path: Path, res, title: str) -> Path:
    """eps_ij of run 0 on every link while both ends are members (red: the sender lies),
    the threshold delta, the lies' start and the instants a link is first flagged."""
    fig, ax = _figure()
    links, t = res.links, res.time
    start = liar_starts(res)
    floor = 1e-3  # eps reaches 0 in the settled formation; a log axis needs a floor [m]
    for e in range(links.size):
        eps = res.epsilon[:, 0, e]
        if not np.isfinite(eps).any():
            continue
        lying = np.isfinite(start[e])
        ax.plot(t, np.maximum(eps, floor), linewidth=1.0 if lying else 0.6, color="#d62728" if lying else "0.55",
                alpha=1.0 if lying else 0.6)
        flagged = res.flagged[:, 0, e]
        if flagged.any():
            k = np.argmax(flagged)
            ax.plot(t[k], max(eps[k], floor), "kx", markersize=6)
    for s0 in np.unique(start[np.isfinite(start)]):
        ax.axvline(s0, color="#d62728", linestyle=":", linewidth=0.9)
    ax.axhline(res.detection.params.delta, color="black", linestyle="--", linewidth=0.9)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("eps_ij [m]")
    ax.set_title(title + " (red: lying sender; dashed: delta; x: flagged)", fontsize="medium")
    return _save(fig, path)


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


def write_junction_report(folder: Path, output, animation: bool = True) -> Path:
    sc = output.loaded.scenario
    res = output.results[0]
    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    note = " (run 0)" if len(output.results) > 1 else ""
    images = [distance_plot(plots / "distance_to_ca.png", res, f"{sc.name}: distance to the CA{note}"),
              speed_plot(plots / "speeds.png", res, f"{sc.name}: speeds{note}"),
              occupancy_plot(plots / "occupancy.png", res, f"{sc.name}: CA occupancy{note}")]
    base = output.baselines[0]
    if base is not None:
        images.append(occupancy_plot(plots / "occupancy_baseline.png", base,
                                     f"{sc.name}: CA occupancy without coordination{note}"))
    if res.flagged is not None:
        images.append(detection_plot(plots / "detection.png", res, f"{sc.name}: collaborative detection{note}"))
    movies = _animate(folder, res, sc.name) if animation else []
    overall = output.metrics["overall"]
    rows = "".join(f"<tr><th>{escape(k)}</th><td>{'—' if v is None else escape(_fmt_number(v))}</td></tr>"
                   for k, v in overall.items() if not isinstance(v, dict))
    detection = _detection_table(overall.get("detection"))
    figs = "".join(f'<figure><img src="plots/{p.name}" alt="{escape(p.stem)}"></figure>' for p in images)
    movie = "".join(f'<figure><img src="{p.name}" alt="animation"><figcaption>Bird\'s-eye view{note}.'
                    f"</figcaption></figure>" for p in movies if p.suffix == ".gif")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{escape(sc.name)}</title>"
            f"<style>{CSS}</style></head><body><h1>{escape(sc.name)}</h1>"
            f"<p class='description'>{escape(sc.description)}</p><h2>Metrics ({output.metrics['runs']} runs)</h2>"
            f"<table class='kv'>{rows}</table>{detection}<h2>Plots</h2>{movie}{figs}"
            f"<h2>Scenario</h2><details><summary>scenario.toml</summary><pre>"
            f"{escape((folder / 'scenario.toml').read_text())}</pre></details></body></html>\n")
    path = folder / "report.html"
    path.write_text(page)
    return path


def _detection_table(d: dict | None) -> str:
    if d is None:
        return ""
    head = (f"<h2>Detection (delta = {_fmt_number(d['delta'])} m)</h2><p>False positives: {d['false_positives']} "
            f"in {d['false_alarm_runs']} of {d['runs']} runs.</p>")
    if not d["attacked_links"]:
        return head
    cells = ("attack_start", "exposed_runs", "detected_runs", "never_engaged_runs", "time_to_detect_mean",
             "time_to_detect_max")
    rows = "".join(f"<tr><th>{escape(link)}</th>" + "".join(
        f"<td>{'—' if row[c] is None else escape(_fmt_number(row[c]))}</td>" for c in cells) + "</tr>"
        for link, row in d["attacked_links"].items())
    titles = "".join(f"<th>{escape(c)}</th>" for c in cells)
    return head + f"<table><tr><th>attacked link</th>{titles}</tr>{rows}</table>"


def _animate(folder, res, name):
    return animation(folder, res, f"{name}: bird's-eye view (run 0)")