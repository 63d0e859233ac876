"""The junction's occupancy timelines and detection statistics as Plotly specifications the
page draws (:mod:`platoonlab.report.interactive`), from the same crossing of run 0 as their
PNGs (:mod:`platoonlab.junction.plots`, drawn with ``--static``): three matplotlib figures
were ~2.5 s of junction-seed-5g's report, beyond its simulation."""

from __future__ import annotations

import numpy as np

from ..report import interactive as ix
from .geometry import conflict_table
from .metrics import occupancy
from .scene import ROUTE_COLOURS

DETECTION_FLOOR = 1e-3  # [m] eps reaches 0 in the settled formation; a log axis needs a floor (as the PNG)


def _label(i, v) -> str:
    from ..scenario.junction import vehicle_label

    return vehicle_label(i, v.model, v.route.arm, v.route.turn)


def occupancy_intervals(res) -> list[tuple[int, float, float, bool]]:
    """(vehicle, entry, exit, clash) of run 0 for every vehicle that entered the conflicting
    area (still inside at the end: exit = the last instant); clash: overlaps a vehicle whose
    route conflicts with its own."""
    occ = occupancy(res)[0]
    table = conflict_table([v.route for v in res.vehicles])
    end = float(res.time[-1])
    out = []
    for i in range(len(res.vehicles)):
        a, b = occ[i]
        if np.isnan(a):
            continue
        b = end if np.isnan(b) else b
        clash = any(table[i, k] and not np.isnan(occ[k, 0]) and occ[k, 0] < b
                    and a < (end if np.isnan(occ[k, 1]) else occ[k, 1]) for k in range(len(res.vehicles)) if k != i)
        out.append((i, float(a), float(b), bool(clash)))
    return out


def occupancy_figure(res, stem: str, title: str, caption: str) -> dict:
    """One bar per vehicle across its time in the conflicting area, coloured by its turn,
    hatched where it overlaps a conflicting vehicle."""
    labels = [_label(i, v) for i, v in enumerate(res.vehicles)]
    bars = occupancy_intervals(res)
    data = [{"type": "bar", "orientation": "h", "name": "in the conflicting area", "showlegend": False,
             "y": [labels[i] for i, _, _, _ in bars], "base": ix.times([a for _, a, _, _ in bars]),
             "x": ix.times([b - a for _, a, b, _ in bars]),
             "marker": {"color": [ROUTE_COLOURS[res.vehicles[i].route.turn] for i, _, _, _ in bars],
                        "pattern": {"shape": ["/" if c else "" for *_, c in bars], "fgcolor": "black"},
                        "line": {"color": ["black" if c else "rgba(0,0,0,0)" for *_, c in bars], "width": 1}},
             "customdata": [ix.times([a, b]) for _, a, b, _ in bars],
             "hovertemplate": "%{y}<br>in %{customdata[0]:.2f} s, out %{customdata[1]:.2f} s<extra></extra>"}]
    lay = ix.layout(title + " (hatched: overlaps a conflicting vehicle)", "time [s]", "",
                    height=int(max(250, 110 + 32 * len(labels))))
    lay["yaxis"].update({"type": "category", "categoryorder": "array", "categoryarray": labels,
                         "autorange": "reversed"})
    lay["margin"]["l"] = 200  # the vehicles' names
    return ix.spec(stem, caption, data, lay, png=f"plots/{stem}.png")


def detection_figure(t: np.ndarray, epsilon: np.ndarray, flagged: np.ndarray, start: np.ndarray, delta: float,
                     title: str, caption: str) -> dict:
    """eps_ij of every link while both ends are members (red: the sender lies), on a log axis
    floored at :data:`DETECTION_FLOOR`; dashed: delta; dotted: the lies' start; x: first flagged."""
    grid = ix.PageGrid(t)
    data, marks = [], []
    honest_shown = lying_shown = False
    for e in range(epsilon.shape[1]):
        eps = epsilon[:, e]
        if not np.isfinite(eps).any():
            continue
        lying = bool(np.isfinite(start[e]))
        shown = lying_shown if lying else honest_shown
        data.append(ix.line(grid, np.maximum(eps, DETECTION_FLOOR), "lying sender" if lying else "honest sender",
                            "#d62728" if lying else "#8c8c8c", width=1.2 if lying else 0.7,
                            group="lying" if lying else "honest", showlegend=not shown, unit="m"))
        lying_shown |= lying
        honest_shown |= not lying
        if flagged[:, e].any():
            k = int(np.argmax(flagged[:, e]))
            marks.append((float(t[k]), max(float(eps[k]), DETECTION_FLOOR)))
    if marks:
        data.append({"type": "scatter", "mode": "markers", "name": "first flagged", "x": ix.times([m[0] for m in marks]),
                     "y": ix.numbers([m[1] for m in marks]), "marker": {"symbol": "x", "size": 8, "color": "black"},
                     "hovertemplate": "flagged at t = %{x:.2f} s<extra></extra>"})
    shapes = ix.hline_shapes([delta], dash="dash", colour="black")
    shapes += [{"type": "line", "xref": "x", "x0": float(s0), "x1": float(s0), "yref": "paper", "y0": 0, "y1": 1,
                "line": {"color": "#d62728", "width": 1, "dash": "dot"}} for s0 in np.unique(start[np.isfinite(start)])]
    lay = ix.layout(title + " (red: lying sender; dashed: delta; x: flagged)", "time [s]", "eps_ij [m]",
                    shapes=shapes)
    lay["yaxis"]["type"] = "log"
    return ix.spec("detection", caption, data, lay, png="plots/detection.png", grid=grid)


def crossing_figures(crossing) -> list[dict]:
    """The page's occupancy timelines (with the baseline's when it ran) and detection
    statistics (when it ran) of a :class:`platoonlab.junction.plots.Crossing`."""
    from .plots import CAPTIONS

    name, note = crossing.scenario.name, crossing.note
    out = [occupancy_figure(crossing.result, "occupancy", f"{name}: CA occupancy{note}", CAPTIONS["occupancy.png"])]
    if crossing.baseline is not None:
        out.append(occupancy_figure(crossing.baseline, "occupancy_baseline",
                                    f"{name}: CA occupancy without coordination{note}",
                                    CAPTIONS["occupancy_baseline.png"]))
    if crossing.detection is not None:
        out.append(detection_figure(*crossing.detection, crossing.scenario.detection.delta,
                                    f"{name}: collaborative detection{note}", CAPTIONS["detection.png"]))
    return out
