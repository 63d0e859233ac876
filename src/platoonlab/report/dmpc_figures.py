"""The DMPC figures (Yan et al. 2020, Figs. 2-6, the waits and the modes) as Plotly
specifications the page draws (:mod:`platoonlab.report.interactive`): the same numbers as
the PNGs of :mod:`platoonlab.report.dmpc_plots` (one reading, :mod:`.dmpc_data`), drawn by
the browser instead of matplotlib (seven PNGs were ~2.4 s of savefig in every DMPC run)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import interactive as ix
from .dmpc_data import CAPTIONS, MODE_NAMES, DmpcSeries, read_dmpc_series

BOUNDS = "#4d4d4d"


def _label(v: int) -> str:
    return "L0" if v == 0 else f"F{v}"


def _vehicle_lines(grid: ix.PageGrid, values: np.ndarray, first: int, unit: str, *, panel: str = "",
                   shape: str | None = None, legend: bool = True) -> list[dict]:
    palette = ix.colours(10)
    out = []
    for c in range(values.shape[1]):
        v = first + c
        trace = ix.line(grid, values[:, c], _label(v), palette[v % 10], width=1.2, group=f"v{v}", unit=unit,
                        shape=shape, showlegend=legend, yaxis=f"y{panel}" if panel else None)
        if panel:
            trace["xaxis"] = f"x{panel}"
        out.append(trace)
    return out


def _bound_shapes(bounds, yref: str = "y", xref: str = "x") -> list[dict]:
    """Dashed horizontal lines at the bounds, across the panel ``xref`` (its domain)."""
    if bounds is None:
        return []
    return [{"type": "line", "xref": f"{xref} domain", "x0": 0, "x1": 1, "yref": yref, "y0": float(b), "y1": float(b),
             "line": {"color": BOUNDS, "width": 1, "dash": "dash"}} for b in bounds]


def _state_figure(s: DmpcSeries, panel) -> dict:
    """(a) the state of every vehicle, (b) the followers' errors to the leader, side by side."""
    grid = ix.PageGrid(s.time)
    data = _vehicle_lines(grid, panel.values, 0, panel.unit)
    data += _vehicle_lines(grid, panel.error, 1, panel.unit, panel="2", legend=False)
    lay = ix.layout(f"{s.name}: {panel.title}", "time [s]", f"{panel.label} [{panel.unit}]", height=400,
                    shapes=_bound_shapes(panel.bounds))
    lay["xaxis"]["domain"] = [0, 0.45]
    lay["xaxis2"] = {"title": {"text": "time [s]"}, "domain": [0.55, 1], "anchor": "y2", "zeroline": False,
                     "showgrid": True, "gridcolor": "#eee"}
    lay["yaxis2"] = {"title": {"text": f"{panel.label} error [{panel.unit}]"}, "anchor": "x2", "zeroline": False,
                     "showgrid": True, "gridcolor": "#eee"}
    lay["annotations"] = [{"text": text, "xref": f"{x} domain", "yref": "paper", "x": 0.5, "y": 1.0,
                           "yanchor": "bottom", "showarrow": False, "font": {"size": 12}}
                          for text, x in (("(a)", "x"), ("(b)", "x2"))]
    return ix.spec(panel.stem, CAPTIONS[panel.stem], data, lay, png=f"plots/{panel.stem}.png", grid=grid)


def _one_panel(s: DmpcSeries, stem: str, title: str, ytitle: str, data: list, grid, bounds=None, **extra) -> dict:
    lay = ix.layout(f"{s.name}: {title}", "time [s]", ytitle, height=400, shapes=_bound_shapes(bounds), **extra)
    return ix.spec(stem, CAPTIONS[stem], data, lay, png=f"plots/{stem}.png", grid=grid)


def _delays_figure(s: DmpcSeries) -> dict:
    palette = ix.colours(10)
    data = [{"type": "scatter", "mode": "lines", "name": f"{i}←{j}", "x": ix.times(lt), "y": ix.numbers(age),
             "line": {"color": palette[i % 10], "width": 0.9}, "opacity": 0.7,
             "hovertemplate": f"{i}←{j}<br>t = %{{x:.2f}} s<br>age %{{y:.3g}} s<extra></extra>"}
            for i, j, lt, age in s.links]
    if s.wait is not None and s.wait.size:
        # Stems as one trace: x0, x0, gap, x1, x1, gap ... (0 up to n_k T), the markers on top.
        x = np.repeat(s.wait_start, 3)
        y = np.stack([np.zeros_like(s.wait), s.wait, np.full_like(s.wait, np.nan)], axis=1).ravel()
        data.append({"type": "scatter", "mode": "lines", "name": "n_k T", "legendgroup": "wait", "x": ix.times(x),
                     "y": ix.numbers(y), "line": {"color": "black", "width": 1}, "hoverinfo": "skip"})
        data.append({"type": "scatter", "mode": "markers", "name": "n_k T", "legendgroup": "wait",
                     "showlegend": False, "x": ix.times(s.wait_start), "y": ix.numbers(s.wait),
                     "marker": {"color": "black", "size": 5},
                     "hovertemplate": "round from t = %{x:.2f} s<br>wait n_k T = %{y:.3g} s<extra></extra>"})
    return _one_panel(s, "dmpc_delays", "information ages and waits", "age, n_k T [s]", data, None)


def dmpc_figures(s: DmpcSeries) -> list[dict]:
    """The Plotly specifications, in the order of the PNGs (``CAPTIONS``)."""
    out = [_state_figure(s, panel) for panel in s.states]
    grid = ix.PageGrid(s.jerk_time)
    out.append(_one_panel(s, "dmpc_jerks", "jerks (Fig. 5)",
                          "Δa per period [m/s²]" if s.jerk_per_step else "jerk [m/s³]",
                          _vehicle_lines(grid, s.jerk, 1, "m/s²" if s.jerk_per_step else "m/s³"), grid,
                          s.jerk_bounds))
    grid = ix.PageGrid(s.time)
    out.append(_one_panel(s, "dmpc_inputs", "inputs (Fig. 6)", "u [m/s²]", _vehicle_lines(grid, s.control, 1, "m/s²"),
                          grid, s.control_bounds))
    out.append(_delays_figure(s))
    if s.modes is not None:
        followers = s.n - 1
        offset = 0.08 * (np.arange(1, followers + 1) - followers / 2)  # the lines side by side, as the PNG
        grid = ix.PageGrid(s.time)
        modes = _vehicle_lines(grid, s.modes + offset, 1, "", shape="hv")
        out.append(_one_panel(s, "dmpc_modes", "DMPC modes", "mode", modes, grid,
                              yaxis={"tickvals": list(range(len(MODE_NAMES))), "ticktext": list(MODE_NAMES),
                                     "range": [-0.5, len(MODE_NAMES) - 0.5],  # every mode, as the PNG
                                     "title": {"text": "mode"}, "zeroline": False, "showgrid": True,
                                     "gridcolor": "#eee"}))
    return out


#: PNG file name -> caption (the files ``run --static`` writes; a folder from before the
#: interactive figures holds only these).
PNG_CAPTIONS = {f"{stem}.png": caption for stem, caption in CAPTIONS.items()}


def controller_figures(run_dir: Path, pngs: bool) -> tuple[list[dict], list[Path]]:
    """The page's DMPC figures of ``run_dir`` and, with ``pngs``, their PNGs (written)."""
    series = read_dmpc_series(run_dir)
    written = []
    if pngs:
        from .dmpc_plots import write_dmpc_plots

        written = write_dmpc_plots(run_dir, series)
    return dmpc_figures(series), written
