"""PNG plots of a run folder, read only from its files (``DIR/plots/*.png``).

matplotlib is imported inside the functions (never at import time) and drawn through
``FigureCanvasAgg`` on plain :class:`matplotlib.figure.Figure` objects, so no pyplot
global state or interactive backend is involved.

Conventions: x-axis "time [s]", colour per vehicle index (tab10 up to 10 vehicles,
viridis beyond), links coloured by their receiver ("i←j" = i receives from j). With more
than one run, run 0 is drawn as lines; spacing errors and speeds also show, over all
runs, the min–max envelope, the 5th–95th percentile band and the median.

Memory does not grow with the number of runs: the Parquet files are read in record
batches, one run at a time (rows come grouped by run, as the run folder writer orders
them), and only what a figure draws is kept: run 0's series, per (vehicle, instant) the
min and max over runs and a fixed-size histogram for the percentiles, per link the age
statistics. Each file is read as: run 0 alone (every column it draws), then the columns
the spread needs twice over all runs (the histograms bin between the min and max of the
first of these passes).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
import math
from dataclasses import dataclass, field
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

#: Columns each file must have; the optional ones may be absent (no ``run``: a single run;
#: no ``control``: accelerations drawn alone; gains and ``flagged`` only exist for some
#: controllers).
TIMESERIES_REQUIRED = ("time", "vehicle", "position", "speed", "acceleration", "spacing_error")
TIMESERIES_OPTIONAL = ("run", "control")
LINKS_REQUIRED = ("time", "receiver", "sender", "age")
LINKS_OPTIONAL = ("run", "flagged") + GAINS
#: The quantities drawn with their spread over runs.
ENVELOPE_QUANTITIES = ("spacing_error", "speed")

BATCH_ROWS = 65_536  # rows per record batch: bounds what the Parquet reader holds at once
READ_BUFFER_BYTES = 1 << 20  # read buffer per column chunk, rather than the whole chunk
SKETCH_BINS = 128  # histogram bins per (vehicle, instant) for the percentiles over runs
AGE_BINS = 1024  # histogram bins per link for ages off the dt lattice (prescribed delays)
MAX_AGE_STEPS = 1 << 16  # a wider age range than this many dt steps is binned as well
LATTICE_TOLERANCE = 1e-6  # [dt steps] an age this close to a whole number of steps is on the lattice
_KEY_COLUMNS = ("run", "vehicle", "receiver", "sender")
_LINK_SHIFT = 1 << 32  # link key = receiver * _LINK_SHIFT + sender: sorts by (receiver, sender)


def envelope_caption(n_runs: int) -> str:
    """What the spacing-error and speed plots show with ``n_runs`` > 1, for the report's caption."""
    if n_runs <= 1:
        return ""
    return (f" Lines: run 0; dashed: median over {n_runs} runs; shaded: min–max (light) and 5th–95th "
            f"percentile (darker) over {n_runs} runs at each instant. The median and percentiles are "
            f"estimated from a {SKETCH_BINS}-bin histogram per vehicle and instant: each lies within "
            f"1/{SKETCH_BINS} of that instant's min–max spread from the exact value.")


# --------------------------------------------------------------------------- reading


def _arrow_errors() -> tuple[type[Exception], ...]:
    """What pyarrow raises for a missing, unreadable or corrupt file or an uncastable column."""
    from pyarrow.lib import ArrowException

    return (OSError, ValueError, ArrowException)


class _Parquet:
    """A Parquet file opened for batch reading, after checking it has the ``required`` columns.

    ``columns`` are the required ones plus those of ``optional`` the file has. Unreadable
    files and missing columns raise :class:`InputError` naming the file (and the columns).
    """

    def __init__(self, path: Path, required: tuple[str, ...], optional: tuple[str, ...]):
        import pyarrow.parquet as pq

        self.path = Path(path)
        try:
            # No pre-buffering (which keeps every row group read so far: memory growing with
            # the file) and a bounded read buffer per column chunk.
            self._file = pq.ParquetFile(self.path, pre_buffer=False, buffer_size=READ_BUFFER_BYTES)
            names = set(self._file.schema_arrow.names)
        except _arrow_errors() as exc:
            raise InputError(f"cannot read parquet file: {exc}", source=str(self.path)) from None
        missing = [c for c in required if c not in names]
        if missing:
            self._file.close()
            listed = ", ".join(repr(c) for c in missing)
            raise InputError(f"missing column{'s' if len(missing) > 1 else ''} {listed} (the plots need "
                             f"{', '.join(required)})", source=str(self.path))
        self.columns = required + tuple(c for c in optional if c in names)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._file.close()

    def batches(self, columns, batch_rows: int = BATCH_ROWS):
        """Record batches of ``columns`` as numpy arrays: keys int64, time and values float64
        (null values become NaN)."""
        try:
            for batch in self._file.iter_batches(batch_size=batch_rows, columns=list(columns)):
                if batch.num_rows:
                    yield {c: self._numpy(c, batch.column(c)) for c in columns}
        except _arrow_errors() as exc:  # a corrupt page surfaces here, not when opening
            raise InputError(f"cannot read parquet file: {exc}", source=str(self.path)) from None

    def _numpy(self, name: str, array) -> np.ndarray:
        import pyarrow as pa

        if name in _KEY_COLUMNS or name == "time":
            if array.null_count:
                raise InputError(f"column {name!r} has null values", source=str(self.path), field=name)
            dtype = np.int64 if name in _KEY_COLUMNS else np.float64
            return np.asarray(array.to_numpy(zero_copy_only=False), dtype=dtype)
        return array.cast(pa.float64()).to_numpy(zero_copy_only=False)


class _LinkKeys:
    """A links.parquet reader whose batches carry one ``link`` key instead of receiver and
    sender (``receiver * 2**32 + sender``: sorting by it sorts by receiver, then sender)."""

    def __init__(self, parquet: _Parquet):
        self._parquet, self.path = parquet, parquet.path
        self.columns = tuple("link" if c == "receiver" else c for c in parquet.columns if c != "sender")

    def batches(self, columns, batch_rows: int = BATCH_ROWS):
        wanted = tuple(c for c in columns if c != "link") + ("receiver", "sender")
        for batch in self._parquet.batches(wanted, batch_rows):
            batch["link"] = batch.pop("receiver") * _LINK_SHIFT + batch.pop("sender")
            yield batch


def _runs(batches, path: Path):
    """Regroup record batches into one run's rows at a time: ``(run id, {column: array})``.

    Batches need not align with runs, but rows must come grouped by run with increasing
    ids (as the run folder writer orders them): holding one run at a time is what bounds
    the memory. Without a ``run`` column every row belongs to run 0.
    """
    current, pieces = None, []
    for batch in batches:
        run = batch.get("run")
        if run is None:
            run = np.zeros(next(iter(batch.values())).size, dtype=np.int64)
        cuts = np.flatnonzero(run[1:] != run[:-1]) + 1
        for start, stop in zip(np.r_[0, cuts], np.r_[cuts, run.size]):
            run_id = int(run[start])
            if run_id != current:
                if current is not None and run_id < current:
                    raise InputError(f"rows are not ordered by run (run {run_id} after run {current})",
                                     source=str(path), field="run")
                if pieces:
                    yield current, _joined(pieces)
                current, pieces = run_id, []
            pieces.append({c: v[start:stop] for c, v in batch.items()})
    if pieces:
        yield current, _joined(pieces)


def _joined(pieces: list[dict]) -> dict:
    if len(pieces) == 1:
        return pieces[0]
    return {c: np.concatenate([p[c] for p in pieces]) for c in pieces[0]}


class _Grid:
    """The instants and keys (vehicles or links) of the first run; every run's rows are
    placed on them as (keys, instants) arrays, NaN where a run has no row."""

    def __init__(self, time: np.ndarray, key: np.ndarray, what: str, path: Path):
        self.times, self.keys = np.unique(time), np.unique(key)
        self.shape = (self.keys.size, self.times.size)
        # The layout of a complete run as the writer orders it, (time, key): a plain reshape.
        self._time_rows = np.repeat(self.times, self.keys.size)
        self._key_rows = np.tile(self.keys, self.times.size)
        self._what, self._path = what, path

    def placer(self, run_id: int, time: np.ndarray, key: np.ndarray):
        """A function turning one of this run's columns into a (keys, instants) array."""
        k, t = self.shape
        if np.array_equal(time, self._time_rows) and np.array_equal(key, self._key_rows):
            return lambda values: values.reshape(t, k).T
        ti = np.minimum(np.searchsorted(self.times, time), t - 1)
        ki = np.minimum(np.searchsorted(self.keys, key), k - 1)
        if not ((self.times[ti] == time) & (self.keys[ki] == key)).all():
            raise InputError(f"run {run_id} has instants or {self._what} that the first run does not have",
                             source=str(self._path))

        def scatter(values):
            out = np.full(self.shape, np.nan)
            out[ki, ti] = values
            return out

        return scatter


def _placed_runs(parquet: _Parquet, key: str, values: tuple[str, ...], what: str, grid: _Grid | None = None,
                 batch_rows: int = BATCH_ROWS):
    """``(grid, run id, {column: (keys, instants) array})`` for each run of the file, with
    the grid of the first run (or the one given)."""
    columns = tuple(c for c in ("run", "time", key) if c in parquet.columns) + values
    for run_id, rows in _runs(parquet.batches(columns, batch_rows), parquet.path):
        if grid is None:
            grid = _Grid(rows["time"], rows[key], what, parquet.path)
        place = grid.placer(run_id, rows["time"], rows[key])
        yield grid, run_id, {c: place(rows[c]) for c in values}


def _first_run(parquet, key: str, values: tuple[str, ...], what: str, batch_rows: int = BATCH_ROWS):
    """``(grid, {column: (keys, instants) array})`` of the file's first run, reading no
    further than the start of the second; ``(None, {})`` for a file without rows. Columns
    only run 0 draws are thus decoded once, not for every run."""
    for grid, _, arrays in _placed_runs(parquet, key, values, what, batch_rows=batch_rows):
        return grid, {c: np.ascontiguousarray(a) for c, a in arrays.items()}
    return None, {}


# --------------------------------------------------------------------------- accumulating


class _Extremes:
    """Per cell, over everything added: min and max (NaN ignored, ±inf kept) and the
    finite min and max (the range the percentile histograms bin)."""

    def __init__(self, shape):
        self.low, self.high = np.full(shape, np.nan), np.full(shape, np.nan)
        self.finite_low, self.finite_high = np.full(shape, np.nan), np.full(shape, np.nan)

    def add(self, values: np.ndarray, axis=None) -> None:
        finite = np.where(np.isinf(values), np.nan, values) if np.isinf(values).any() else values
        for acc, new, reduce in ((self.low, values, np.fmin), (self.high, values, np.fmax),
                                 (self.finite_low, finite, np.fmin), (self.finite_high, finite, np.fmax)):
            if axis is not None:
                new = reduce.reduce(new, axis=axis)
            reduce(acc, new, out=acc)


class _Histogram:
    """Per cell, counts of values in ``bins`` equal bins from ``low``, ``width`` wide.

    Binned (``lattice`` false): ``low``..``high`` is the cell's finite range, and a
    quantile is interpolated within its bin, so it lies within one ``width`` of the exact
    value (and the cell's min and max are exact). On the lattice (``lattice`` true) every
    value is ``low + j * width`` for a whole ``j`` and the bins are those points: exact.
    Counts are stored bin-major, (bins, cells): neighbouring cells (instants) mostly fall
    in the same bin, so the increments of one run touch memory in order.
    """

    def __init__(self, low, high, width, bins: int, lattice: bool, dtype):
        self.shape, self.bins, self.lattice = np.shape(low), bins, lattice
        self.low, self.high, self.width = (np.ravel(np.asarray(a, dtype=float)) for a in (low, high, width))
        with np.errstate(divide="ignore"):
            self._scale = np.where(self.width > 0, 1.0 / self.width, 0.0)
        self.counts = np.zeros((bins, self.low.size), dtype=dtype)

    @classmethod
    def binned(cls, low, high, bins: int, dtype=np.uint32) -> "_Histogram":
        """``bins`` equal bins over each cell's finite range ``low``..``high``."""
        with np.errstate(all="ignore"):
            width = high / bins - low / bins  # not (high - low) / bins: no overflow near ±max float
        return cls(low, high, width, bins, False, dtype)

    @classmethod
    def on_lattice(cls, low, step: float, bins: int, dtype=np.int64) -> "_Histogram":
        """One bin per point ``low + j * step``, j = 0 .. bins - 1."""
        return cls(low, low + (bins - 1) * step, np.full(np.shape(low), step), bins, True, dtype)

    def _bin(self, values: np.ndarray, low, scale):
        """Bin index of each value (clipped into range) and which values count (finite)."""
        with np.errstate(all="ignore"):
            x = (values - low) * scale
            j = np.rint(x) if self.lattice else np.floor(x)
        ok = np.isfinite(j)
        return np.clip(np.where(ok, j, 0), 0, self.bins - 1).astype(np.intp), ok

    def add_one_per_cell(self, values: np.ndarray) -> None:
        """Add ``values`` shaped like the cells: one value per cell (one run), so no count
        is incremented twice and a fancy-indexed increment is exact."""
        j, ok = self._bin(np.ravel(values), self.low, self._scale)
        index = (j * self.low.size + np.arange(self.low.size))[ok]
        flat = self.counts.reshape(-1)
        flat[index] += 1

    def add_along_rows(self, values: np.ndarray) -> None:
        """Add ``values`` (cells, n): many values per cell."""
        j, ok = self._bin(values, self.low[:, None], self._scale[:, None])
        index = (j * self.low.size + np.arange(values.shape[0])[:, None])[ok]
        self.counts += np.bincount(index, minlength=self.counts.size).reshape(self.counts.shape).astype(
            self.counts.dtype, copy=False)

    def quantiles(self, qs: tuple[float, ...]) -> list[np.ndarray]:
        """numpy's default ('linear') q-quantile of each cell's counted values for each q of
        ``qs``, NaN for a cell with none: between the order statistics of ranks
        floor((n - 1) q) and the next."""
        out = [np.full(self.low.size, np.nan) for _ in qs]
        chunk = 4096  # cells at a time: bounds the (bins, cells) temporaries
        for start in range(0, self.low.size, chunk):
            cells = slice(start, start + chunk)
            counts = self.counts[:, cells].astype(np.int64)
            cum = np.cumsum(counts, axis=0)
            n = cum[-1]
            for q, values in zip(qs, out):
                h = (n - 1) * q
                below = np.floor(h)
                lower = self._order_statistic(counts, cum, below, cells)
                upper = self._order_statistic(counts, cum, np.minimum(below + 1, n - 1), cells)
                with np.errstate(all="ignore"):
                    values[cells] = np.where(n > 0, lower + (upper - lower) * (h - below), np.nan)
        return [values.reshape(self.shape) for values in out]

    def _order_statistic(self, counts, cum, rank, cells: slice):
        """The value of 0-based ``rank`` in each of ``cells``: its bin's lattice point, or a
        position within its bin by its rank among the bin's values."""
        low, high, width = self.low[cells], self.high[cells], self.width[cells]
        rank = np.maximum(rank, 0).astype(np.int64)
        j = np.minimum((cum <= rank).sum(axis=0), self.bins - 1)  # first bin counting past rank
        if self.lattice:
            return low + j * width
        in_bin = np.take_along_axis(counts, j[None], axis=0)[0]
        before = np.take_along_axis(cum, j[None], axis=0)[0] - in_bin
        with np.errstate(all="ignore"):
            value = np.clip(low + (j + (rank - before + 0.5) / in_bin) * width, low, high)
        n = cum[-1]
        return np.where(rank == 0, low, np.where(rank == n - 1, high, value))


@dataclass
class Band:
    """Over runs, per (vehicle, instant): min and max (exact) and the 5th, 50th and 95th
    percentiles (from a histogram: each within ``resolution`` of the exact value)."""

    low: np.ndarray
    high: np.ndarray
    p5: np.ndarray
    median: np.ndarray
    p95: np.ndarray
    resolution: np.ndarray


@dataclass
class VehicleSeries:
    """What the vehicle figures draw, from timeseries.parquet."""

    times: np.ndarray  # (T,) [s]
    vehicles: np.ndarray  # (K,)
    n_runs: int
    first_run: dict[str, np.ndarray]  # column -> (K, T), the file's first run (run 0)
    bands: dict[str, Band] = field(default_factory=dict)  # ENVELOPE_QUANTITIES, with more than one run


@dataclass
class AgeStats:
    """Per shown link, over all runs and times: mean, 95th percentile and max information age.
    ``p95_binned`` false: exact (ages on the dt lattice); true: within ``p95_resolution``."""

    mean: np.ndarray
    p95: np.ndarray
    max: np.ndarray
    p95_binned: bool
    p95_resolution: np.ndarray
    resets: np.ndarray | None = None  # per shown link, over all runs: how often the age fell (a fresher beacon)


@dataclass
class LinkSeries:
    """What the link figures draw, from links.parquet."""

    times: np.ndarray  # (T,) [s]
    receivers: np.ndarray  # (L,), every link of the first run, by (receiver, sender)
    senders: np.ndarray
    n_runs: int
    first_run: dict[str, np.ndarray]  # column -> (L, T)
    shown: np.ndarray  # indices of the links drawn one by one (at most MAX_LINKS)
    age: AgeStats  # of the shown links


def accumulate_timeseries(path: Path, batch_rows: int = BATCH_ROWS) -> VehicleSeries | None:
    """Read ``timeseries.parquet`` in batches into run 0's series and, with more than one
    run, the bands of :data:`ENVELOPE_QUANTITIES`; None for a file without rows."""
    with _Parquet(path, TIMESERIES_REQUIRED, TIMESERIES_OPTIONAL) as parquet:
        values = tuple(c for c in parquet.columns if c not in ("run", "time", "vehicle"))
        grid, first = _first_run(parquet, "vehicle", values, "vehicles", batch_rows)
        if grid is None:
            return None
        extremes = {c: _Extremes(grid.shape) for c in ENVELOPE_QUANTITIES}
        n_runs = 0
        for _, _, arrays in _placed_runs(parquet, "vehicle", ENVELOPE_QUANTITIES, "vehicles", grid, batch_rows):
            for c, acc in extremes.items():
                acc.add(arrays[c])
            n_runs += 1
        series = VehicleSeries(grid.times, grid.keys, n_runs, first)
        if n_runs > 1:
            dtype = np.uint16 if n_runs < np.iinfo(np.uint16).max else np.uint32
            sketches = {c: _Histogram.binned(e.finite_low, e.finite_high, SKETCH_BINS, dtype)
                        for c, e in extremes.items()}
            for _, _, arrays in _placed_runs(parquet, "vehicle", ENVELOPE_QUANTITIES, "vehicles", grid, batch_rows):
                for c, sketch in sketches.items():
                    sketch.add_one_per_cell(arrays[c])
            for c, sketch in sketches.items():
                p5, median, p95 = sketch.quantiles((0.05, 0.5, 0.95))
                series.bands[c] = Band(extremes[c].low, extremes[c].high, p5, median, p95,
                                       sketch.width.reshape(sketch.shape))
        return series


def _shown_links(n_links: int, limit: int) -> np.ndarray:
    """Too many links: an evenly spread subset (over receivers, then senders)."""
    return np.unique(np.linspace(0, n_links - 1, min(n_links, limit)).round().astype(int))


def _on_lattice(age: np.ndarray, dt: float | None) -> bool:
    """Are all finite ``age`` whole multiples of ``dt`` (beacon mode)?"""
    if dt is None:
        return False
    steps = age[np.isfinite(age)] / dt
    return bool((np.abs(steps - np.rint(steps)) <= LATTICE_TOLERANCE).all())


class _AgeSummary:
    """Per link, over everything added: sum and count (the mean), extremes, and whether
    every finite age so far is a whole multiple of ``dt``."""

    def __init__(self, n_links: int, dt: float | None):
        self.total, self.count = np.zeros(n_links), np.zeros(n_links, dtype=np.int64)
        self.resets = np.zeros(n_links, dtype=np.int64)
        self.extremes = _Extremes(n_links)
        self.dt, self.on_lattice = dt, dt is not None

    def add(self, age: np.ndarray) -> None:
        """Add ``age`` (links, T) of one run."""
        self.total += np.nansum(age, axis=1)
        self.count += (~np.isnan(age)).sum(axis=1)
        with np.errstate(invalid="ignore"):
            self.resets += (np.diff(age, axis=1) < 0).sum(axis=1)  # a fresher beacon arrived
        self.extremes.add(age, axis=1)
        self.on_lattice = self.on_lattice and _on_lattice(age, self.dt)

    def histogram(self) -> _Histogram:
        """An empty histogram for the 95th percentile: on the dt lattice one bin per step
        from the link's smallest age (exact), unless that is more than MAX_AGE_STEPS bins;
        otherwise AGE_BINS bins over the link's range (binned)."""
        low, high = self.extremes.finite_low, self.extremes.finite_high
        if self.on_lattice:
            with np.errstate(invalid="ignore"):
                steps = np.nan_to_num(np.rint((high - low) / self.dt), nan=0.0)
            bins = int(steps.max(initial=0)) + 1
            if bins <= MAX_AGE_STEPS:
                return _Histogram.on_lattice(low, self.dt, bins)
        return _Histogram.binned(low, high, AGE_BINS, np.int64)


def accumulate_links(path: Path, dt: float | None = None, max_links: int = MAX_LINKS,
                     batch_rows: int = BATCH_ROWS) -> LinkSeries | None:
    """Read ``links.parquet`` in batches into run 0's series and the shown links' age
    statistics over all runs and times (the 95th percentile exact when every age is a
    whole multiple of ``dt``, binned otherwise); None for a file without rows."""
    with _Parquet(path, LINKS_REQUIRED, LINKS_OPTIONAL) as parquet:
        keys = _LinkKeys(parquet)
        values = tuple(c for c in parquet.columns if c not in ("run", "time", "receiver", "sender"))
        grid, first = _first_run(keys, "link", values, "links", batch_rows)
        if grid is None:
            return None
        shown = _shown_links(grid.keys.size, max_links)
        summary, n_runs = _AgeSummary(shown.size, dt), 0
        for _, _, arrays in _placed_runs(keys, "link", ("age",), "links", grid, batch_rows):
            summary.add(arrays["age"][shown])
            n_runs += 1
        histogram = summary.histogram()
        for _, _, arrays in _placed_runs(keys, "link", ("age",), "links", grid, batch_rows):
            histogram.add_along_rows(arrays["age"][shown])
        (p95,) = histogram.quantiles((0.95,))
        with np.errstate(all="ignore"):
            mean = summary.total / summary.count
        resolution = np.zeros(shown.size) if histogram.lattice else histogram.width
        age = AgeStats(mean, p95, summary.extremes.high, not histogram.lattice, resolution, summary.resets)
        return LinkSeries(grid.times, grid.keys // _LINK_SHIFT, grid.keys % _LINK_SHIFT, n_runs, first,
                          shown, age)


# --------------------------------------------------------------------------- folder metadata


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


def _manifest_dt(run_dir: Path) -> float | None:
    try:
        dt = float(json.loads((run_dir / "manifest.json").read_text(encoding="utf-8")).get("dt"))
    except (OSError, ValueError, TypeError, AttributeError):
        return None
    return dt if math.isfinite(dt) and dt > 0 else None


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
    return f" (run 0; spread over {n_runs} runs)" if envelope else f" (run 0 of {n_runs})"


def _attack_windows(run_dir: Path) -> list[tuple[float, float]]:
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text())
    except (OSError, ValueError):
        return []
    return [tuple(w) for a in manifest.get("attack_windows", []) for w in a.get("windows", [])]


def _shade(ax, windows) -> None:
    for i, (a, b) in enumerate(windows):
        ax.axvspan(a, b, color="#d62728", alpha=0.08, linewidth=0, label="attack" if i == 0 else None)


def _band_legend(band: Band | None) -> list:
    """Grey legend entries for what the shading and the dashed lines of a band mean."""
    if band is None:
        return []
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


def read_series(run_dir: Path) -> tuple[VehicleSeries | None, LinkSeries | None]:
    """What the platoon's figures draw, read from ``run_dir``'s Parquet files in batches:
    ``timeseries.parquet`` (required) and ``links.parquet`` (optional)."""
    run_dir = Path(run_dir)
    ts_path = run_dir / "timeseries.parquet"
    if not ts_path.is_file():
        raise InputError("not a run folder (no timeseries.parquet)", source=str(run_dir))
    vehicles = accumulate_timeseries(ts_path)
    links_path = run_dir / "links.parquet"
    links = accumulate_links(links_path, _manifest_dt(run_dir)) if links_path.is_file() else None
    return vehicles, links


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
    name = _scenario_name(run_dir)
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
    colours, cmap = _colour_table(n_vehicles)
    t, keys, first, n_runs = series.times, series.vehicles, series.first_run, series.n_runs
    windows = _attack_windows(run_dir)
    draw = {
        "positions": lambda: _vehicle_plot(plots / "positions.png", f"{name}: positions", "position [m]", t, keys,
                                           first["position"], colours, cmap, n_runs),
        "spacing_errors": lambda: _vehicle_plot(
            plots / "spacing_errors.png", f"{name}: spacing errors", "spacing error [m]", t, keys,
            first["spacing_error"], colours, cmap, n_runs, band=series.bands.get("spacing_error"), skip_leader=True,
            settling_band=_settling_band(run_dir), windows=windows),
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
    n = max(n_vehicles, int(recv.max()) + 1, int(max(send.max(), 0)) + 1)
    colours, cmap = _colour_table(n)
    styles = _link_styles(recv[shown], send[shown], colours)
    out = []
    gains = [g for g in GAINS if g in first and not np.isnan(first[g][shown]).all()]
    if gains and "gains" in want:
        out.append(_link_plot(plots / "gains.png", f"{name}: adaptive gains", links.times,
                              [f"{g} [{GAIN_UNITS[g]}]" for g in gains], [first[g][shown] for g in gains],
                              styles, colours, cmap, recv.size, links.n_runs))
    if "information_age" in want:
        out.append(_age_plot(plots / "information_age.png", f"{name}: information age", links.times,
                             first["age"][shown], links.age, styles, recv.size))
    if "flagged" in first and "detection" in want:
        out.append(_detection_plot(plots / "detection.png", f"{name}: detected vehicles", links.times,
                                   first["flagged"], recv, send, _attack_windows(run_dir)))
    return out
