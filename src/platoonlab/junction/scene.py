"""The junction's bird's-eye view as a scene the page plays (:mod:`platoonlab.report.scene`):
the roads, the conflicting area, the cooperation zone and the vehicles as oriented
rectangles coloured by their turn, run 0, over the part of the run where something happens
(from shortly before the first vehicle enters the cooperation zone to shortly after the
last one leaves the conflicting area) — the frames :func:`platoonlab.junction.plots.animation`
draws into a GIF."""

from __future__ import annotations

import numpy as np

from ..report.scene import coords
from .metrics import occupancy

ROUTE_COLOURS = {"straight": "#1f77b4", "right": "#2ca02c", "left": "#d62728"}
FPS = 8
SIZE_PX = 460
HALF_WIDTH = 0.9  # [m] half a vehicle's width as drawn


def frame_indices(res, fps: int = FPS) -> np.ndarray:
    """Record indices of the animated frames (one per 1/fps s of simulated time)."""
    j = res.junction
    occ = occupancy(res)[0]
    in_cz = np.flatnonzero((res.p[:, 0] <= j.cz_radius).any(axis=1))
    t0 = res.time[in_cz[0]] - 2.0 if in_cz.size else res.time[0]
    t1 = np.nanmax(occ[:, 1]) + 4.0 if np.isfinite(occ[:, 1]).any() else res.time[-1]
    step = max(1, int(round(1.0 / fps / np.diff(res.time[:2])[0]))) if res.time.size > 1 else 1
    k = np.arange(0, res.time.size, step)
    return k[(res.time[k] >= t0) & (res.time[k] <= t1)]


def vehicle_corners(route, s: np.ndarray, length: float) -> np.ndarray:
    """(F, 8) corners back-right, front-right, front-left, back-left of a vehicle whose front is
    at arc length ``s`` (F,) on ``route``."""
    front, back = route.point(s), route.point(s - length)
    d = front - back
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / (np.linalg.norm(d, axis=1, keepdims=True) + 1e-12) * HALF_WIDTH
    return np.concatenate([back - n, front - n, front + n, back + n], axis=1)


def junction_scene(res, title: str) -> dict | None:
    """The scene of run 0 of the crossing result ``res``."""
    frames = frame_indices(res)
    if frames.size == 0:
        return None
    j = res.junction
    view = float(min(j.arm_length, j.cz_radius + 30))
    w = j.lane_width
    polygons = np.stack([vehicle_corners(v.route, res.s[frames, 0, i], v.length) for i, v in enumerate(res.vehicles)],
                        axis=1)  # (F, n, 8)
    legend = [{"label": f"{turn}", "colour": colour} for turn, colour in ROUTE_COLOURS.items()
              if any(v.route.turn == turn for v in res.vehicles)]
    legend += [{"label": "conflicting area", "colour": "#f4a6a6"}, {"label": "cooperation zone", "colour": "#666666",
                                                                     "dash": True}]
    return {"title": title, "width": SIZE_PX, "height": SIZE_PX, "fps": FPS, "background": "#e8efe6",
            "view": [-view, view, -view, view],
            "still": [{"rect": [-j.arm_length, -w, 2 * j.arm_length, 2 * w], "fill": "#bbbbbb"},
                      {"rect": [-w, -j.arm_length, 2 * w, 2 * j.arm_length], "fill": "#bbbbbb"},
                      {"rect": [-j.h, -j.h, j.ca_size, j.ca_size], "fill": "#f4a6a6"},
                      {"circle": [0.0, 0.0, j.cz_radius], "stroke": "#666666", "dash": [3, 3]}],
            "times": coords(res.time[frames], 3), "stamp": [f"t = {res.time[k]:.1f} s" for k in frames],
            "layers": [{"polygons": coords(polygons),
                        "fill": [ROUTE_COLOURS[v.route.turn] for v in res.vehicles]}],
            "legend": legend}
