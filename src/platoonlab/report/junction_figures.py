"""The junction kind's interactive figures (Plotly specifications, drawn by the page): the
distance of each vehicle to the conflicting area and its speed, run 0, read from
``timeseries.parquet`` in record batches (the other runs are never decoded)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import interactive as ix
from .junction_tables import vehicle_names
from .reduce import ParquetColumns, first_run

CAPTIONS = {
    "distance_to_ca": "Distance of each vehicle to the conflicting area ; shaded: below zero, inside or past "
                      "it. Click a vehicle in the legend to hide it, double-click to show it "
                      "alone.",
    "speeds": "Speed of each vehicle.",
}


def build_figures(run_dir: Path, name: str, runs) -> list[dict]:
    """The junction's interactive figures (run 0), each paired with its PNG."""
    run_dir = Path(run_dir)
    with ParquetColumns(run_dir / "timeseries.parquet", ("time", "vehicle", "distance_to_ca", "speed"), ("run",)) as parquet:
        grid, first = first_run(parquet, "vehicle", ("distance_to_ca", "speed"), "vehicles")
    if grid is None:
        return []
    page = ix.PageGrid(grid.times)
    palette = ix.colours(int(grid.keys.max()) + 1)
    note = f" (run 0 of {runs})" if isinstance(runs, int) and runs > 1 else ""
    names = vehicle_names(run_dir)
    out = []
    for column, fig, png, ylabel, unit in (("distance_to_ca", "distance_to_ca", "distance_to_ca.png",
                                            "distance to the conflicting area [m]", "m"),
                                           ("speed", "speeds", "speeds.png", "speed [m/s]", "m/s")):
        data = [ix.line(page, first[column][k], names.get(int(v), f"vehicle {int(v)}"), palette[int(v) % len(palette)], unit=unit)
                for k, v in enumerate(grid.keys) if not np.isnan(first[column][k]).all()]
        layout = ix.layout(f"{name}: {ylabel.split(' [')[0]}{note}", "time [s]", ylabel)
        if column == "distance_to_ca":
            finite = first[column][np.isfinite(first[column])]
            low = float(max(finite.min(), -60.0)) if finite.size else -60.0
            layout["shapes"] = [{"type": "rect", "xref": "paper", "x0": 0, "x1": 1, "yref": "y", "y0": 0,
                                 "y1": min(low, 0.0), "fillcolor": ix.ATTACK_FILL, "line": {"width": 0},
                                 "layer": "below"}]
        out.append(ix.spec(fig, CAPTIONS[fig], data, layout, png=f"plots/{png}", grid=page))
    return out
