"""PNG plots of a run folder, read only from its files (``DIR/plots/*.png``).

matplotlib is imported inside the functions (never at import time) and drawn through
``FigureCanvasAgg`` on plain :class:`matplotlib.figure.Figure` objects, so no pyplot
global state or interactive backend is involved.

Conventions: x-axis "time [s]", colour per vehicle index (tab10 up to 10 vehicles,
viridis beyond), links coloured by their receiver ("i←j" = i receives from j). With more
than one run, run 0 is drawn as lines; spacing errors and speeds also show the min–max
envelope over all runs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from .style import DPI, FIGSIZE, new_figure, save_figure  # noqa: F401 (DPI, FIGSIZE re-exported)

#: Every plot this module can write, in report order.
PLOT_NAMES = ("positions", "spacing_errors", "speeds", "accelerations", "gains", "information_age", "detection",
              "roc")

GAINS = ("rho", "beta", "gamma")
GAIN_UNITS = {"rho": "1/s²", "beta": "1/s", "gamma": "-"}
MAX_LINKS = 64  # more links than this are not drawn one by one (unreadable and slow)
MAX_LEGEND = 40  # more entries than this get a colour bar instead of a legend
DENSE_TURNS = 150  # lines reversing direction more often than this are drawn solid
THIN_BUCKETS = 600  # ~ one per pixel column: longer lines are min/max-decimated
_LINESTYLES = ("-", "--", ":", "-.")


# --------------------------------------------------------------------------- data


def _cube_from_layout(run, mid, inner):
    """Shapes (R, M, I) if rows are ordered (run, mid, inner) and complete, else None."""
    n = run.size
    change = (run != run[0]) | (mid != mid[0])
    ni = int(np.argmax(change)) if change.any() else n
    if ni == 0 or n % ni:
        return None
    m = n // ni
    inner2 = inner.reshape(m, ni)
    if not (inner2 == inner2[0]).all() or np.unique(inner2[0]).size != ni:
        return None
    mid2 = mid.reshape(m, ni)
    run2 = run.reshape(m, ni)
    if not ((mid2 == mid2[:, :1]).all() and (run2 == run2[:, :1]).all()):
        return None
    mid_g, run_g = mid2[:, 0], run2[:, 0]
    new_run = run_g != run_g[0]
    nm = int(np.argmax(new_run)) if new_run.any() else m
    if m % nm:
        return None
    r = m // nm
    mid3 = mid_g.reshape(r, nm)
    run3 = run_g.reshape(r, nm)
    if not (mid3 == mid3[0]).all() or np.unique(mid3[0]).size != nm:
        return None
    if not (run3 == run3[:, :1]).all() or np.unique(run3[:, 0]).size != r:
        return None
    return r, nm, ni


def _cube(run, time, key, columns: dict[str, np.ndarray]):
    """Pivot a tidy table into ``(runs, keys, times, {name: array (R, K, T)})``.

    Fast paths for rows already ordered (run, time, key) or (run, key, time) and complete
    (plain reshapes); otherwise sort with ``np.lexsort``; an incomplete table is scattered
    into NaN-filled arrays.
    """
    if run.size == 0:
        empty = np.zeros((0, 0, 0))
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0), {k: empty for k in columns}

    shape = _cube_from_layout(run, time, key)  # (R, T, K), as the run folder writer orders
    if shape is not None:
        r, t, k = shape
        runs = run[:: t * k]
        times = time[: t * k : k]
        keys = key[:k]
        return runs, keys, times, {n: v.reshape(r, t, k).transpose(0, 2, 1) for n, v in columns.items()}

    order = None
    shape = _cube_from_layout(run, key, time)  # (R, K, T)
    if shape is None:
        order = np.lexsort((time, key, run))
        run, time, key = run[order], time[order], key[order]
        shape = _cube_from_layout(run, key, time)
    if shape is not None:
        r, k, t = shape
        runs = run[:: k * t]
        keys = key[: k * t : t]
        times = time[:t]
        out = {}
        for n, v in columns.items():
            v = v if order is None else v[order]
            out[n] = v.reshape(r, k, t)
        return runs, keys, times, out

    # Incomplete table: scatter into NaN-filled arrays.
    runs, ri = np.unique(run, return_inverse=True)
    keys, ki = np.unique(key, return_inverse=True)
    times, ti = np.unique(time, return_inverse=True)
    out = {}
    for n, v in columns.items():
        v = v[order]
        a = np.full((runs.size, keys.size, times.size), np.nan)
        a[ri, ki, ti] = v
        out[n] = a
    return runs, keys, times, out


def _read(path: Path, wanted: tuple[str, ...]):
    """The columns of ``wanted`` that the parquet file has, as numpy arrays."""
    import pyarrow.parquet as pq

    try:
        names = set(pq.read_schema(path).names)
        present = [c for c in wanted if c in names]
        table = pq.read_table(path, columns=present)
    except (OSError, ValueError) as exc:  # pyarrow errors derive from these
        raise InputError(f"cannot read parquet file: {exc}", source=str(path)) from None
    out = {}
    for c in present:
        col = table.column(c)
        arr = col.to_numpy()
        if arr.dtype == object:  # nulls in a non-float column
            arr = np.array([np.nan if x is None else x for x in arr], dtype=float)
        out[c] = arr
    return out, table.num_rows


def _scenario_name(run_dir: Path) -> str:
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
        name = manifest.get("scenario_name") if isinstance(manifest, dict) else None
    except (OSError, ValueError):
        name = None
    return str(name) if name else run_dir.name


def _settling_band(run_dir: Path) -> float | None:
    try:
        band = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8")).get("settling_band")
        band = float(band)
    except (OSError, ValueError, TypeError, AttributeError):
        return None
    return band if math.isfinite(band) and band > 0 else None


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
    return f" (run 0; shaded: min–max over {n_runs} runs)" if envelope else f" (run 0 of {n_runs})"


def _attack_windows(run_dir: Path) -> list[tuple[float, float]]:
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text())
    except (OSError, ValueError):
        return []
    return [tuple(w) for a in manifest.get("attack_windows", []) for w in a.get("windows", [])]


def _shade(ax, windows) -> None:
    for i, (a, b) in enumerate(windows):
        ax.axvspan(a, b, color="#d62728", alpha=0.08, linewidth=0, label="attack" if i == 0 else None)


def _vehicle_plot(path, title, ylabel, t, keys, cube, colours, cmap, envelope=False, skip_leader=False,
                  band=None, windows=()):
    fig, (ax,) = _new_figure()
    _shade(ax, windows)
    n_runs = cube.shape[0]
    drawn = 0
    with np.errstate(all="ignore"):
        lo = np.fmin.reduce(cube, axis=0) if envelope and n_runs > 1 else None
        hi = np.fmax.reduce(cube, axis=0) if envelope and n_runs > 1 else None
    tt, yy = _thin(t, cube[0])
    if lo is not None:
        tb, lo, hi = _thin_band(t, lo, hi)
    for k, v in enumerate(keys):
        v = int(v)
        if skip_leader and v == 0:
            continue
        if np.isnan(yy[k]).all():
            continue
        c = colours[v % len(colours)]
        if lo is not None:
            ax.fill_between(tb, lo[k], hi[k], color=c, alpha=0.18, linewidth=0)
        ax.plot(tt[k], yy[k], color=c, linewidth=1.1, label=_vehicle_label(v))
        drawn += 1
    handles = None
    if band is not None:
        ax.axhline(band, color="0.4", linestyle=":", linewidth=0.9)
        ax.axhline(-band, color="0.4", linestyle=":", linewidth=0.9)
    ax.set_title(title + _run_note(n_runs, envelope), fontsize="medium")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    if t.size:
        ax.set_xlim(t[0], t[-1])
    if drawn <= MAX_LEGEND:
        handles, _ = ax.get_legend_handles_labels()
        drawn += bool(windows)
        if band is not None:
            from matplotlib.lines import Line2D

            handles.append(Line2D([], [], color="0.4", linestyle=":", linewidth=0.9,
                                  label=f"settling band ±{band:g} m"))
    return _finish(fig, ax, path, drawn + (band is not None), cmap=cmap, vmax=len(colours) - 1,
                   handles=handles)


def _accel_plot(path, title, t, keys, acc, ctrl, colours, cmap):
    from matplotlib.lines import Line2D

    fig, (ax,) = _new_figure()
    drawn = 0
    ta, aa = _thin(t, acc[0])
    if ctrl is not None:
        tc, cc = _thin(t, ctrl[0])
    for k, v in enumerate(keys):
        v = int(v)
        c = colours[v % len(colours)]
        ax.plot(ta[k], aa[k], color=c, linewidth=1.1, label=_vehicle_label(v))
        if ctrl is not None:
            ax.plot(tc[k], cc[k], color=c, linewidth=0.6, linestyle="--")
        drawn += 1
    ax.set_title(title + _run_note(acc.shape[0], False), fontsize="medium")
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


def _link_plot(path, title, t, ylabels, cubes, styles, colours, cmap, n_links_total):
    nrows = len(cubes)
    height = FIGSIZE[1] if nrows == 1 else 1.2 + 2.3 * nrows
    fig, axes = _new_figure(height=height, nrows=nrows)
    n_runs = cubes[0].shape[0]
    note = _run_note(n_runs, False)
    if n_links_total > len(styles):
        note += f" — {len(styles)} of {n_links_total} links"
    for ax, ylabel, cube in zip(axes, ylabels, cubes):
        tt, yy = _thin(t, cube[0])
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


def _age_plot(path, title, t, age, styles, n_links_total, window: float = 2.0, traced: int = 3):
    """Information age: the sawtooth over the first seconds, and per-link statistics.

    Over a whole run the age of 10 Hz beacons is a solid band; what a reader wants is
    its shape (left: first ``window`` s of run 0, a few links) and how old each link's
    information gets (right: mean, 95th percentile and maximum over all runs and times).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(styles)
    fig = Figure(figsize=(FIGSIZE[0], max(FIGSIZE[1], 1.0 + 0.22 * n)), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, width_ratios=[1.3, 1.0])
    early = t <= (t[0] + window if t.size else 0.0)
    for k, (c, ls, label) in enumerate(styles[:traced]):
        left.step(t[early], age[0, k, early], where="post", color=c, linestyle=ls, linewidth=1.0, label=label)
    left.set_xlabel("time [s]")
    left.set_ylabel("information age [s]")
    left.set_title(f"first {window:g} s, run 0", fontsize="small")
    left.legend(fontsize="x-small", loc="upper right")
    left.grid(True, alpha=0.3, linewidth=0.6)
    flat = age.transpose(1, 0, 2).reshape(n, -1)
    with np.errstate(all="ignore"):
        mean, p95, top = np.nanmean(flat, axis=1), np.nanpercentile(flat, 95, axis=1), np.nanmax(flat, axis=1)
    y = np.arange(n)
    right.barh(y, mean, color=[c for c, _, _ in styles], alpha=0.7, label="mean")
    right.plot(p95, y, "k|", markersize=9, label="95th percentile")
    right.plot(top, y, "kx", markersize=5, label="max")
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


def write_plots(run_dir: Path) -> list[Path]:
    """Render ``run_dir``'s files into ``run_dir/plots/*.png``; return the written paths.

    Reads ``timeseries.parquet`` (required), ``links.parquet`` (optional: information age
    and adaptive gains), ``manifest.json`` (scenario name) and ``metrics.json`` (settling
    band). Plots of :data:`PLOT_NAMES` that the data do not support are not written, and a
    stale copy of one from an earlier rendering is removed.
    """
    run_dir = Path(run_dir)
    ts_path = run_dir / "timeseries.parquet"
    if not ts_path.is_file():
        raise InputError("not a run folder (no timeseries.parquet)", source=str(run_dir))
    plots = run_dir / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    name = _scenario_name(run_dir)
    written: list[Path] = []

    quantities = ("position", "speed", "acceleration", "control", "spacing_error")
    data, n_rows = _read(ts_path, ("run", "time", "vehicle") + quantities)
    if "time" not in data or "vehicle" not in data:
        raise InputError("timeseries.parquet needs columns 'time' and 'vehicle'", source=str(ts_path))
    if n_rows:
        run = data.pop("run", np.zeros(n_rows, dtype=np.int64))
        time = data.pop("time").astype(float, copy=False)
        vehicle = data.pop("vehicle")
        _, keys, t, cube = _cube(run, time, vehicle, {k: v.astype(float, copy=False) for k, v in data.items()})
        n_vehicles = int(keys.max()) + 1 if keys.size else 1
        colours, cmap = _colour_table(n_vehicles)
        if "position" in cube:
            written.append(_vehicle_plot(plots / "positions.png", f"{name}: positions", "position [m]",
                                         t, keys, cube["position"], colours, cmap))
        if "spacing_error" in cube:
            written.append(_vehicle_plot(plots / "spacing_errors.png", f"{name}: spacing errors",
                                         "spacing error [m]", t, keys, cube["spacing_error"], colours, cmap,
                                         envelope=True, skip_leader=True, band=_settling_band(run_dir),
                                         windows=_attack_windows(run_dir)))
        if "speed" in cube:
            written.append(_vehicle_plot(plots / "speeds.png", f"{name}: speeds", "speed [m/s]",
                                         t, keys, cube["speed"], colours, cmap, envelope=True,
                                         windows=_attack_windows(run_dir)))
        if "acceleration" in cube:
            written.append(_accel_plot(plots / "accelerations.png", f"{name}: accelerations and control",
                                       t, keys, cube["acceleration"], cube.get("control"), colours, cmap))
    else:
        n_vehicles = 1
        colours, cmap = _colour_table(1)

    links_path = run_dir / "links.parquet"
    if links_path.is_file():
        data, n_rows = _read(links_path, ("run", "time", "receiver", "sender", "age", "flagged") + GAINS)
        if n_rows and {"time", "receiver", "sender"} <= data.keys():
            run = data.pop("run", np.zeros(n_rows, dtype=np.int64))
            time = data.pop("time").astype(float, copy=False)
            receiver = data.pop("receiver").astype(np.int64)
            sender = data.pop("sender").astype(np.int64)
            base = int(max(sender.max(), 0)) + 1
            link = receiver * base + sender
            _, lkeys, t, cube = _cube(run, time, link, {k: v.astype(float, copy=False) for k, v in data.items()})
            recv, send = lkeys // base, lkeys % base
            n = max(n_vehicles, int(recv.max()) + 1, base)
            if n != n_vehicles:
                colours, cmap = _colour_table(n)
            # Too many links: an evenly spread subset (over receivers, then senders).
            shown = np.unique(np.linspace(0, len(lkeys) - 1, min(len(lkeys), MAX_LINKS)).round().astype(int))
            styles = _link_styles(recv[shown], send[shown], colours)
            gains = [g for g in GAINS if g in cube and not np.isnan(cube[g][0, shown]).all()]
            if gains:
                written.append(_link_plot(plots / "gains.png", f"{name}: adaptive gains", t,
                                          [f"{g} [{GAIN_UNITS[g]}]" for g in gains], [cube[g][:, shown] for g in gains],
                                          styles, colours, cmap, len(lkeys)))
            if "age" in cube:
                written.append(_age_plot(plots / "information_age.png", f"{name}: information age", t,
                                         cube["age"][:, shown], styles, len(lkeys)))
            if "flagged" in cube:
                written.append(_detection_plot(plots / "detection.png", f"{name}: detected vehicles", t,
                                               cube["flagged"][0], recv, send, _attack_windows(run_dir)))
    roc = _roc_data(run_dir)
    if roc is not None:
        written.append(_roc_plot(plots / "roc.png", f"{name}: detection ROC over delta", roc))

    kept = {p.stem for p in written}
    for stale in PLOT_NAMES:
        if stale not in kept:
            (plots / f"{stale}.png").unlink(missing_ok=True)
    return written
