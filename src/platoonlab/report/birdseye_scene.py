"""The platoon's bird's-eye view as a scene the page plays (:mod:`platoonlab.report.scene`):
what :func:`platoonlab.report.birdseye.write_animation` draws into a video, as data. Run 0,
a camera centred on the platoon, the road, the vehicles (leader black), the gap ahead of
each follower coloured by its spacing error, the beacon links i←j as arcs coloured by the
age of the information they carry (red: flagged by the detection)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .birdseye import (CAR_HALF_WIDTH, FLAGGED, FRESH, LOST, MARK_SPACING, MAX_FRAMES, ROAD_HALF_WIDTH, STALE,
                       _lengths, frame_indices)
from .scene import FPS, coords, scale_colours

WIDTH_PX, HEIGHT_PX = 720, 220
STYLES = [{"stroke": FRESH, "width": 1.0}, {"stroke": STALE, "width": 1.0},
          {"stroke": LOST, "width": 1.0, "dash": [2, 3]}, {"stroke": FLAGGED, "width": 2.0}]


def _arc_height(span: int) -> float:
    return 1.0 + 1.6 * math.log2(1 + span)  # [m] above the road: longer links higher


def platoon_scene(run_dir: Path, vehicles, links, title: str, max_frames: int = MAX_FRAMES) -> dict | None:
    """The scene of run 0 of ``vehicles`` (a VehicleSeries) and ``links`` (a LinkSeries or None)."""
    position, error = vehicles.first_run["position"], vehicles.first_run["spacing_error"]
    keys = vehicles.vehicles.astype(int)
    order = np.argsort(keys)
    keys, position, error = keys[order], position[order], error[order]
    speed = vehicles.first_run["speed"][order] if "speed" in vehicles.first_run else None
    n = keys.size
    t = vehicles.times
    frames = frame_indices(t.size, t, max_frames)
    if frames.size == 0 or n == 0:
        return None
    length, period = _lengths(Path(run_dir), int(keys.max()) + 1)
    length = length[keys]

    x = position[:, frames]
    rear = x - length[:, None]
    with np.errstate(invalid="ignore"):
        centre = 0.5 * (np.nanmax(x, axis=0) + np.nanmin(rear, axis=0))
    centre = np.where(np.isfinite(centre), centre, 0.0)
    extent = np.nanmax(x, axis=0) - np.nanmin(rear, axis=0)
    width = float(np.nanmax(extent)) if np.isfinite(extent).any() else 50.0
    width = max(width, 20.0) * 1.12 + 8.0  # the whole platoon in every frame, with a margin
    e = error[:, frames]
    e_max = float(np.nanmax(np.abs(e))) if np.isfinite(e).any() else 0.0
    e_max = max(e_max, 0.05)
    max_span = int(keys.max() - keys.min()) if n > 1 else 1
    top = ROAD_HALF_WIDTH + 1.0 + _arc_height(max_span)

    rel_x, rel_rear = x - centre, rear - centre
    layers = [
        {"dashes": {"offset": coords(-centre % MARK_SPACING), "spacing": MARK_SPACING, "length": 3.0,
                    "y": [ROAD_HALF_WIDTH - 0.25, -(ROAD_HALF_WIDTH - 0.25)]}, "stroke": "#ffffff", "width": 1.5},
        # the gap ahead of follower i: from its front to the rear of the vehicle ahead
        {"rects": {"x": coords(rel_x[1:].T), "w": coords(np.maximum(rel_rear[:-1] - rel_x[1:], 0.0).T),
                   "y": -0.35, "h": 0.7},
         "fill": {"values": coords(e[1:].T, 3), "scale": {"min": -e_max, "max": e_max,
                                                          "colours": scale_colours("RdBu")}}},
    ]
    if links is not None and links.times.size:
        index = {int(v): k for k, v in enumerate(keys)}
        rows = [(k, index[int(links.receivers[k])], index[int(links.senders[k])]) for k in links.shown
                if int(links.receivers[k]) in index and int(links.senders[k]) in index]
        if rows:
            lk = np.minimum(np.searchsorted(links.times, t[frames] - 1e-9), links.times.size - 1)
            age = links.first_run["age"][[r for r, _, _ in rows]][:, lk]
            flagged = links.first_run.get("flagged")
            style = np.full(age.shape, 2)
            style[np.isfinite(age) & (age <= 5 * period)] = 1
            style[np.isfinite(age) & (age <= 1.5 * period)] = 0
            if flagged is not None:
                style[flagged[[r for r, _, _ in rows]][:, lk] > 0.5] = 3
            mid = rel_x - length[:, None] / 2
            layers.append({"arcs": {"x0": coords(mid[[s for _, _, s in rows]].T), "x1": coords(mid[[r for _, r, _ in rows]].T),
                                    "base": ROAD_HALF_WIDTH + 0.3,
                                    "height": [round(_arc_height(abs(int(keys[r]) - int(keys[s]))), 2) for _, r, s in rows],
                                    "style": style.T.tolist()}, "styles": STYLES})
            legend = [{"label": f"link age ≤ {1.5 * period:g} s", "colour": FRESH}, {"label": "older", "colour": STALE},
                      {"label": f"> {5 * period:g} s", "colour": LOST, "dash": True}]
            if flagged is not None:
                legend.append({"label": "flagged", "colour": FLAGGED})
        else:
            legend = []
    else:
        legend = []
    layers.append({"rects": {"x": coords(rel_rear.T), "w": coords(length), "y": -CAR_HALF_WIDTH,
                             "h": 2 * CAR_HALF_WIDTH},
                   "fill": ["#1b1b1b" if k == 0 else "#334a66" for k in keys], "stroke": "#000000"})
    lead = speed[0, frames] if speed is not None else np.full(frames.size, np.nan)
    stamp = [f"t = {t[k]:6.1f} s   leader {v:5.1f} m/s" for k, v in zip(frames, lead)]
    return {"title": title, "width": WIDTH_PX, "height": HEIGHT_PX, "fps": FPS, "background": "#e8efe6",
            "view": [-width / 2, width / 2, -ROAD_HALF_WIDTH - 1.0, top],
            "still": [{"rect": [-width, -ROAD_HALF_WIDTH, 2 * width, 2 * ROAD_HALF_WIDTH], "fill": "#c4c4c4"}],
            "times": coords(t[frames], 3), "stamp": stamp, "layers": layers, "legend": legend,
            "colourbar": {"label": "spacing error [m] (red: closer than desired)", "min": -round(e_max, 2),
                          "max": round(e_max, 2), "colours": scale_colours("RdBu")}}
