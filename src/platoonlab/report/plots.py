"""PNG plots of a run folder (``DIR/plots/*.png``), drawn from what
:mod:`platoonlab.report.reduce` read of its files.

matplotlib is imported inside the functions (never at import time) and drawn through
``FigureCanvasAgg`` on plain :class:`matplotlib.figure.Figure` objects, so no pyplot
global state or interactive backend is involved.

Conventions: x-axis "time [s]", colour per vehicle index (tab10 up to 10 vehicles,
viridis beyond), links coloured by their receiver ("i←j" = i receives from j). With more
than one run, run 0 is drawn as lines; spacing errors and speeds also show, over all
runs, the min–max envelope, the 5th–95th percentile band and the median.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .reduce import (GAIN_UNITS, GAINS, SKETCH_BINS, AgeStats, Band, LinkSeries, VehicleSeries, attack_windows,
                     read_series, scenario_name, settling_band)
from .style import DPI, FIGSIZE, load_matplotlib, new_figure, save_figure

#: Every plot this module can write, in report order.
PLOT_NAMES = ("positions", "spacing_errors", "speeds", "accelerations", "gains", "information_age", "detection",
              "roc")

MAX_LEGEND = 40  # more entries than this get a colour bar instead of a legend
DENSE_TURNS = 150  # lines reversing direction more often than this are drawn solid
THIN_BUCKETS = 600  # ~ one per pixel column: longer lines are min/max-decimated
_LINESTYLES = ("-", "--", ":", "-.")


def envelope_caption(n_runs: int) -> str:
    """What the spacing-error and speed plots show with ``n_runs`` > 1, for the report's caption."""
    if n_runs <= 1:
        return ""
    return (f" Lines: run 0; dashed: median over {n_runs} runs; shaded: min–max (light) and 5th–95th "
            f"percentile (darker) over {n_runs} runs at each instant. The median and percentiles are "
            f"estimated from a {SKETCH_BINS}-bin histogram per vehicle and instant: each lies within "
            f"1/{SKETCH_BINS} of that instant's min–max spread from the exact value.")


# --------------------------------------------------------------------------- drawing


def _thin(t, y, buckets: int = THIN_BUCKETS):
    """Min/max decimation of lines ``y`` (K, T) over ``t`` (T,): per bucket of consecutive
    samples keep the smallest and the largest (in time order), plus both ends. At about one
    bucket per pixel column the drawing looks the same and is several times faster.
    Returns ``(tt, yy)`` of shape (K, P). NaNs are kept (they break the line as before).
    """
    k, n = y.shape
    if n <= 2 * buckets + 2:
        return np.broadcast_to(t, y.shape), y
    size = -(-n // buckets)
    nb = -(-n // size)
    pad = nb * size - n
    yp = np.pad(y, ((0, 0), (0, pad)), mode="edge") if pad else y
    blocks = yp.reshape(k, nb, size)
    i_min, i_max = blocks.argmin(axis=2), blocks.argmax(axis=2)  # a NaN wins both: kept
    base = np.arange(nb) * size
    idx = np.stack([np.minimum(i_min, i_max) + base, np.maximum(i_min, i_max) + base], axis=2)
    idx = np.minimum(idx.reshape(k, 2 * nb), n - 1)
    idx = np.concatenate([np.zeros((k, 1), idx.dtype), idx, np.full((k, 1), n - 1, idx.dtype)], axis=1)
    return t[idx], np.take_along_axis(y, idx, axis=1)


def _dense(yy, turns: int = DENSE_TURNS):
    """Per line: does it reverse direction more than ``turns`` times? Dashes cannot be seen
    on such a line (e.g. the sawtooth of an information age) and are slow to draw."""
    with np.errstate(invalid="ignore"):
        d = np.sign(np.diff(yy, axis=1))
        return (np.abs(np.diff(d, axis=1)) == 2).sum(axis=1) > turns


def _thin_band(t, lo, hi, buckets: int = THIN_BUCKETS):
    """Conservative decimation of a band lo..hi (K, T): per bucket its min of lo and max of
    hi, held from the bucket's first to its last instant. Returns (tt (P,), lo, hi)."""
    k, n = lo.shape
    if n <= 2 * buckets + 2:
        return t, lo, hi
    size = -(-n // buckets)
    nb = -(-n // size)
    pad = nb * size - n
    if pad:
        lo = np.pad(lo, ((0, 0), (0, pad)), mode="edge")
        hi = np.pad(hi, ((0, 0), (0, pad)), mode="edge")
    lo_b = np.fmin.reduce(lo.reshape(k, nb, size), axis=2)
    hi_b = np.fmax.reduce(hi.reshape(k, nb, size), axis=2)
    first = np.arange(nb) * size
    last = np.minimum(first + size - 1, n - 1)
    tt = np.stack([t[first], t[last]], axis=1).ravel()
    return tt, np.repeat(lo_b, 2, axis=1), np.repeat(hi_b, 2, axis=1)


def _new_figure(height: float = FIGSIZE[1], nrows: int = 1):
    return new_figure(height, nrows)


def _colour_table(n: int):
    """Colour of vehicle index 0..n-1."""
    load_matplotlib()
    from matplotlib import colormaps

    if n <= 10:
        cmap = colormaps["tab10"]
        return [cmap(i) for i in range(max(n, 1))], None
    cmap = colormaps["viridis"]
    return [cmap(i / (n - 1)) for i in range(n)], cmap


def _vehicle_label(v: int) -> str:
    return "leader" if v == 0 else f"vehicle {v}"


def _finish(fig, ax, path: Path, n_entries: int, cmap=None, cbar_label: str = "vehicle", vmax: int = 1,
            handles=None):
    """Legend (outside right, or below when long, or a colour bar when huge), save, close."""
    if n_entries > MAX_LEGEND and cmap is not None:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        fig.set_layout_engine("constrained")
        sm = ScalarMappable(norm=Normalize(0, max(vmax, 1)), cmap=cmap)
        fig.colorbar(sm, ax=fig.axes, label=cbar_label, fraction=0.04, pad=0.01)
        if handles:
            fig.axes[0].legend(handles=handles, loc="upper right", fontsize="small")
        layout = False
    elif n_entries > 16:
        ncol = min(8, n_entries)
        rows = math.ceil(n_entries / ncol)
        fig.set_figheight(fig.get_figheight() + 0.22 * rows)
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol,
                  fontsize="x-small", frameon=False)
        layout = True
    elif n_entries > 0 and len(fig.axes) > 1:
        # Stacked subplots: one legend for the figure, right of all of them.
        fig.set_layout_engine("constrained")
        fig.legend(handles=handles or ax.get_legend_handles_labels()[0], loc="outside right upper",
                   fontsize="small")
        layout = False
    elif n_entries > 0:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small",
                  borderaxespad=0.0)
        layout = True
    else:
        layout = True
    if layout:
        fig.tight_layout()
    return save_figure(fig, path)


def _run_note(n_runs: int, envelope: bool) -> str:
    if n_runs <= 1:
        return ""
    return f" (run 0; spread over {n_runs} runs)" if envelope else f" (run 0 of {n_runs})"


def _shade(ax, windows) -> None:
    for i, (a, b) in enumerate(windows):
        ax.axvspan(a, b, color="#d62728", alpha=0.08, linewidth=0, label="attack" if i == 0 else None)


def _band_legend(band: Band | None) -> list:
    """Grey legend entries for what the shading and the dashed lines of a band mean."""
    if band is None:
        return []
    load_matplotlib()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [Patch(color="0.5", alpha=0.15, linewidth=0, label="min–max"),
            Patch(color="0.5", alpha=0.40, linewidth=0, label="5th–95th percentile"),
            Line2D([], [], color="0.3", linewidth=0.7, linestyle="--", label="median")]


def _vehicle_plot(path, title, ylabel, t, keys, first, colours, cmap, n_runs, band: Band | None = None,
                  skip_leader=False, settling_band=None, windows=()):
    """Run 0's ``first`` (K, T) per vehicle; with a ``band`` (more than one run) also its
    min–max and 5th–95th percentile shaded and its median dashed, in the vehicle's colour."""
    fig, (ax,) = _new_figure()
    _shade(ax, windows)
    drawn = 0
    tt, yy = _thin(t, first)
    if band is not None:
        t_env, low, high = _thin_band(t, band.low, band.high)
        t_pct, p5, p95 = _thin_band(t, band.p5, band.p95)
        t_med, median = _thin(t, band.median)
    for k, v in enumerate(keys):
        v = int(v)
        if skip_leader and v == 0:
            continue
        if np.isnan(yy[k]).all():
            continue
        c = colours[v % len(colours)]
        if band is not None:
            ax.fill_between(t_env, low[k], high[k], color=c, alpha=0.15, linewidth=0)
            ax.fill_between(t_pct, p5[k], p95[k], color=c, alpha=0.30, linewidth=0)
            ax.plot(t_med[k], median[k], color=c, linewidth=0.7, linestyle="--")
        ax.plot(tt[k], yy[k], color=c, linewidth=1.1, label=_vehicle_label(v))
        drawn += 1
    handles = None
    if settling_band is not None:
        ax.axhline(settling_band, color="0.4", linestyle=":", linewidth=0.9)
        ax.axhline(-settling_band, color="0.4", linestyle=":", linewidth=0.9)
    ax.set_title(title + _run_note(n_runs, band is not None), fontsize="medium")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    if t.size:
        ax.set_xlim(t[0], t[-1])
    extra = _band_legend(band)
    if drawn <= MAX_LEGEND:
        handles, _ = ax.get_legend_handles_labels()
        drawn += bool(windows)
        if settling_band is not None:
            from matplotlib.lines import Line2D

            handles.append(Line2D([], [], color="0.4", linestyle=":", linewidth=0.9,
                                  label=f"settling band ±{settling_band:g} m"))
        handles += extra
    elif extra:
        handles = extra
    return _finish(fig, ax, path, drawn + (settling_band is not None) + len(extra), cmap=cmap,
                   vmax=len(colours) - 1, handles=handles)


def _accel_plot(path, title, t, keys, acc, ctrl, colours, cmap, n_runs):
    """Run 0's acceleration ``acc`` (K, T) per vehicle and its control command ``ctrl``."""
    from matplotlib.lines import Line2D

    fig, (ax,) = _new_figure()
    drawn = 0
    ta, aa = _thin(t, acc)
    if ctrl is not None:
        tc, cc = _thin(t, ctrl)
    for k, v in enumerate(keys):
        v = int(v)
        c = colours[v % len(colours)]
        ax.plot(ta[k], aa[k], color=c, linewidth=1.1, label=_vehicle_label(v))
        if ctrl is not None:
            ax.plot(tc[k], cc[k], color=c, linewidth=0.6, linestyle="--")
        drawn += 1
    ax.set_title(title + _run_note(n_runs, False), fontsize="medium")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("acceleration [m/s²]")
    if t.size:
        ax.set_xlim(t[0], t[-1])
    extra = []
    if ctrl is not None:
        extra = [Line2D([], [], color="0.3", linewidth=1.1, label="acceleration"),
                 Line2D([], [], color="0.3", linewidth=0.6, linestyle="--", label="control command")]
    if drawn <= MAX_LEGEND:
        handles = ax.get_legend_handles_labels()[0] + extra
    else:
        handles = extra
    return _finish(fig, ax, path, drawn + len(extra), cmap=cmap, vmax=len(colours) - 1, handles=handles)


def _link_styles(receivers, senders, colours):
    """(colour, linestyle, label) per link: colour of the receiver, style by sender rank."""
    styles = []
    rank: dict[int, int] = {}
    for r, s in zip(receivers, senders):
        r, s = int(r), int(s)
        i = rank.get(r, 0)
        rank[r] = i + 1
        styles.append((colours[r % len(colours)], _LINESTYLES[i % len(_LINESTYLES)], f"{r}←{s}"))
    return styles


def _link_plot(path, title, t, ylabels, series, styles, colours, cmap, n_links_total, n_runs):
    """One panel per run-0 array of ``series`` (links, T), a line per link."""
    nrows = len(series)
    height = FIGSIZE[1] if nrows == 1 else 1.2 + 2.3 * nrows
    fig, axes = _new_figure(height=height, nrows=nrows)
    note = _run_note(n_runs, False)
    if n_links_total > len(styles):
        note += f" — {len(styles)} of {n_links_total} links"
    for ax, ylabel, values in zip(axes, ylabels, series):
        tt, yy = _thin(t, values)
        dense = _dense(yy)
        for k, (c, ls, label) in enumerate(styles):
            ax.plot(tt[k], yy[k], color=c, linestyle="-" if dense[k] else ls, linewidth=0.9, label=label)
        ax.set_ylabel(ylabel)
    axes[0].set_title(title + note, fontsize="medium")
    axes[-1].set_xlabel("time [s]")
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    if t.size:
        axes[0].set_xlim(t[0], t[-1])
    n = len(styles)
    handles = axes[0].get_legend_handles_labels()[0] if n <= MAX_LEGEND else None
    legend_ax = axes[0] if n <= 16 else axes[-1]
    return _finish(fig, legend_ax, path, n, cmap=cmap, cbar_label="receiver", vmax=len(colours) - 1,
                   handles=handles)


def _age_plot(path, title, t, age, stats: AgeStats, styles, n_links_total, window: float = 2.0, traced: int = 3):
    """Information age: the sawtooth over the first seconds, and per-link statistics.

    Over a whole run the age of 10 Hz beacons is a solid band; what a reader wants is
    its shape (left: first ``window`` s of run 0, a few links) and how old each link's
    information gets (right: ``stats``, mean, 95th percentile and maximum over all runs
    and times). ``age`` (links, T) is run 0's.
    """
    load_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(styles)
    fig = Figure(figsize=(FIGSIZE[0], max(FIGSIZE[1], 1.0 + 0.22 * n)), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, width_ratios=[1.3, 1.0])
    early = t <= (t[0] + window if t.size else 0.0)
    for k, (c, ls, label) in enumerate(styles[:traced]):
        left.step(t[early], age[k, early], where="post", color=c, linestyle=ls, linewidth=1.0, label=label)
    left.set_xlabel("time [s]")
    left.set_ylabel("information age [s]")
    left.set_title(f"first {window:g} s, run 0", fontsize="small")
    left.legend(fontsize="x-small", loc="upper right")
    left.grid(True, alpha=0.3, linewidth=0.6)
    y = np.arange(n)
    right.barh(y, stats.mean, color=[c for c, _, _ in styles], alpha=0.7, label="mean")
    right.plot(stats.p95, y, "k|", markersize=9,
               label="95th percentile (binned)" if stats.p95_binned else "95th percentile")
    right.plot(stats.max, y, "kx", markersize=5, label="max")
    right.set_yticks(y, [label for _, _, label in styles], fontsize="x-small")
    right.invert_yaxis()
    right.set_xlabel("information age [s]")
    note = f" ({n} of {n_links_total} links)" if n_links_total > n else ""
    right.set_title("per link, all runs" + note, fontsize="small")
    right.legend(fontsize="x-small", ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.12), frameon=False)
    right.grid(True, axis="x", alpha=0.3, linewidth=0.6)
    fig.suptitle(title, fontsize="medium")
    return save_figure(fig, path)


def _detection_plot(path, title, t, flagged, recv, send, windows):
    """Which neighbours each observer has flagged, over time (run 0): one row per link
    that was ever flagged, filled while flagged; attack windows shaded."""
    fig, (ax,) = _new_figure(height=max(2.6, 1.2 + 0.3 * max(1, int((flagged > 0.5).any(axis=1).sum()))))
    _shade(ax, windows)
    rows = np.flatnonzero((flagged > 0.5).any(axis=1))
    for y, k in enumerate(rows):
        on = flagged[k] > 0.5
        ax.fill_between(t, y - 0.35, y + 0.35, where=on, step="post", color="#d62728", linewidth=0)
    ax.set_yticks(range(len(rows)), [f"{recv[k]}←{send[k]}" for k in rows], fontsize="small")
    ax.set_ylim(-0.8, max(len(rows), 1) - 0.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("observer ← flagged")
    if t.size:
        ax.set_xlim(t[0], t[-1])
    note = "" if rows.size else " — nobody flagged"
    ax.set_title(title + " (run 0)" + note, fontsize="medium")
    fig.tight_layout()
    return save_figure(fig, path)


def _roc_data(run_dir: Path):
    try:
        metrics = json.loads((run_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    roc = metrics.get("detection", {}).get("roc")
    if not roc or all(x is None for x in roc["detection_rate"]):
        return None
    return roc


def _roc_plot(path, title, roc):
    fig, (ax,) = _new_figure()
    fpr = np.array([np.nan if x is None else x for x in roc["false_alarm_rate"]])
    tpr = np.array([np.nan if x is None else x for x in roc["detection_rate"]])
    delta = np.array(roc["delta"])
    ax.plot(fpr, tpr, "o-", markersize=3, linewidth=1.2, color="#1f77b4")
    for d, offset in ((0.5, (6, -12)), (2.0, (6, 6))):  # the seed's delta, and a cautious one
        k = np.argmin(np.abs(delta - d))
        if np.isfinite(fpr[k]) and np.isfinite(tpr[k]):
            ax.annotate(f"δ = {delta[k]:g} m", (fpr[k], tpr[k]), textcoords="offset points", xytext=offset,
                        fontsize="x-small")
    ax.plot([0, 1], [0, 1], color="0.6", linestyle=":", linewidth=0.9)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("false-alarm rate (honest links)")
    ax.set_ylabel("detection rate (attacked links)")
    ax.set_title(title, fontsize="medium")
    fig.tight_layout()
    return save_figure(fig, path)


# --------------------------------------------------------------------------- public


def write_plots(run_dir: Path, series: tuple[VehicleSeries | None, LinkSeries | None] | None = None,
                names: Iterable[str] | None = None) -> list[Path]:
    """Render ``run_dir``'s files into ``run_dir/plots/*.png``; return the written paths.
    ``names``: only these of :data:`PLOT_NAMES` (default all; the page draws the others itself).

    Reads ``timeseries.parquet`` (required), ``links.parquet`` (optional: information age,
    adaptive gains, detection), ``manifest.json`` (scenario name, dt, attack windows) and
    ``metrics.json`` (settling band, ROC), each Parquet file in batches (or takes ``series``,
    what :func:`read_series` returned). A missing required
    column or an unreadable Parquet file raises :class:`InputError` before anything is
    drawn. Plots of :data:`PLOT_NAMES` that the data do not support are not written, and a
    stale copy of one from an earlier rendering is removed (one outside ``names`` is kept).
    """
    run_dir = Path(run_dir)
    want = frozenset(PLOT_NAMES if names is None else names)
    vehicles, links = read_series(run_dir) if series is None else series

    plots = run_dir / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    name = scenario_name(run_dir)
    written: list[Path] = []
    n_vehicles = 1
    if vehicles is not None:
        n_vehicles = int(vehicles.vehicles.max()) + 1 if vehicles.vehicles.size else 1
        written += _vehicle_plots(plots, name, vehicles, n_vehicles, run_dir, want)
    if links is not None:
        written += _link_plots(plots, name, links, n_vehicles, run_dir, want)
    roc = _roc_data(run_dir) if "roc" in want else None
    if roc is not None:
        written.append(_roc_plot(plots / "roc.png", f"{name}: detection ROC over delta", roc))

    kept = {p.stem for p in written}
    for stale in want & set(PLOT_NAMES):
        if stale not in kept:
            (plots / f"{stale}.png").unlink(missing_ok=True)
    return written


def _vehicle_plots(plots: Path, name: str, series: VehicleSeries, n_vehicles: int, run_dir: Path,
                   want: frozenset = frozenset(PLOT_NAMES)) -> list[Path]:
    """Positions, spacing errors, speeds, accelerations (those in ``want``)."""
    if not want & {"positions", "spacing_errors", "speeds", "accelerations"}:
        return []  # the page draws them all: no matplotlib
    colours, cmap = _colour_table(n_vehicles)
    t, keys, first, n_runs = series.times, series.vehicles, series.first_run, series.n_runs
    windows = attack_windows(run_dir)
    draw = {
        "positions": lambda: _vehicle_plot(plots / "positions.png", f"{name}: positions", "position [m]", t, keys,
                                           first["position"], colours, cmap, n_runs),
        "spacing_errors": lambda: _vehicle_plot(
            plots / "spacing_errors.png", f"{name}: spacing errors", "spacing error [m]", t, keys,
            first["spacing_error"], colours, cmap, n_runs, band=series.bands.get("spacing_error"), skip_leader=True,
            settling_band=settling_band(run_dir), windows=windows),
        "speeds": lambda: _vehicle_plot(plots / "speeds.png", f"{name}: speeds", "speed [m/s]", t, keys,
                                        first["speed"], colours, cmap, n_runs, band=series.bands.get("speed"),
                                        windows=windows),
        "accelerations": lambda: _accel_plot(plots / "accelerations.png", f"{name}: accelerations and control", t,
                                             keys, first["acceleration"], first.get("control"), colours, cmap, n_runs),
    }
    return [fn() for key, fn in draw.items() if key in want]


def _link_plots(plots: Path, name: str, links: LinkSeries, n_vehicles: int, run_dir: Path,
                want: frozenset = frozenset(PLOT_NAMES)) -> list[Path]:
    """Adaptive gains and information age of the shown links; detection over every link."""
    recv, send, shown, first = links.receivers, links.senders, links.shown, links.first_run
    gains = [g for g in GAINS if g in first and not np.isnan(first[g][shown]).all()]
    if not ((gains and "gains" in want) or "information_age" in want or ("flagged" in first and "detection" in want)):
        return []  # nothing to draw (the page draws them): no matplotlib
    n = max(n_vehicles, int(recv.max()) + 1, int(max(send.max(), 0)) + 1)
    colours, cmap = _colour_table(n)
    styles = _link_styles(recv[shown], send[shown], colours)
    out = []
    if gains and "gains" in want:
        out.append(_link_plot(plots / "gains.png", f"{name}: adaptive gains", links.times,
                              [f"{g} [{GAIN_UNITS[g]}]" for g in gains], [first[g][shown] for g in gains],
                              styles, colours, cmap, recv.size, links.n_runs))
    if "information_age" in want:
        out.append(_age_plot(plots / "information_age.png", f"{name}: information age", links.times,
                             first["age"][shown], links.age, styles, recv.size))
    if "flagged" in first and "detection" in want:
        out.append(_detection_plot(plots / "detection.png", f"{name}: detected vehicles", links.times,
                                   first["flagged"], recv, send, attack_windows(run_dir)))
    return out
