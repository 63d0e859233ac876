"""The reductions behind a platoon run's figures, read only from its files: the Parquet
time series and link tables reduced, in record batches, to what a figure draws, and the
few run-folder facts the figures need (scenario name, dt, settling band, attack windows).
The drawing is :mod:`platoonlab.report.plots` (PNGs) and
:mod:`platoonlab.report.platoon_figures` (the page's interactive figures).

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
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import InputError

GAINS = ("rho", "beta", "gamma")
GAIN_UNITS = {"rho": "1/s²", "beta": "1/s", "gamma": "-"}
MAX_LINKS = 64  # more links than this are not drawn one by one (unreadable and slow)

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


# --------------------------------------------------------------------------- reading


def _arrow_errors() -> tuple[type[Exception], ...]:
    """What pyarrow raises for a missing, unreadable or corrupt file or an uncastable column."""
    from pyarrow.lib import ArrowException

    return (OSError, ValueError, ArrowException)


class ParquetColumns:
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

    def single_run(self) -> bool:
        """Does the file hold one run only (no ``run`` column, or the run column's statistics
        say min == max over every row group)? Then run 0's arrays are all the runs, and the
        passes over every run need not read the file again (without statistics: False)."""
        if "run" not in self.columns:
            return True
        meta = self._file.metadata
        lows, highs = [], []
        for g in range(meta.num_row_groups):
            group = meta.row_group(g)
            column = next(group.column(j) for j in range(group.num_columns) if group.column(j).path_in_schema == "run")
            stats = column.statistics
            if stats is None or not stats.has_min_max:
                return False
            lows.append(stats.min)
            highs.append(stats.max)
        return bool(lows) and min(lows) == max(highs)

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
        if pa.types.is_floating(array.type):  # nulls become NaN; no cast, whose pyarrow.compute import took ~0.1 s
            return np.asarray(array.to_numpy(zero_copy_only=False), dtype=np.float64)
        return array.cast(pa.float64()).to_numpy(zero_copy_only=False)


class _LinkKeys:
    """A links.parquet reader whose batches carry one ``link`` key instead of receiver and
    sender (``receiver * 2**32 + sender``: sorting by it sorts by receiver, then sender)."""

    def __init__(self, parquet: ParquetColumns):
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


def _placed_runs(parquet: ParquetColumns, key: str, values: tuple[str, ...], what: str, grid: _Grid | None = None,
                 batch_rows: int = BATCH_ROWS):
    """``(grid, run id, {column: (keys, instants) array})`` for each run of the file, with
    the grid of the first run (or the one given)."""
    columns = tuple(c for c in ("run", "time", key) if c in parquet.columns) + values
    for run_id, rows in _runs(parquet.batches(columns, batch_rows), parquet.path):
        if grid is None:
            grid = _Grid(rows["time"], rows[key], what, parquet.path)
        place = grid.placer(run_id, rows["time"], rows[key])
        yield grid, run_id, {c: place(rows[c]) for c in values}


def first_run(parquet, key: str, values: tuple[str, ...], what: str, batch_rows: int = BATCH_ROWS):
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
    with ParquetColumns(path, TIMESERIES_REQUIRED, TIMESERIES_OPTIONAL) as parquet:
        values = tuple(c for c in parquet.columns if c not in ("run", "time", "vehicle"))
        grid, first = first_run(parquet, "vehicle", values, "vehicles", batch_rows)
        if grid is None:
            return None
        if parquet.single_run():  # no bands to draw: the file is not read again
            return VehicleSeries(grid.times, grid.keys, 1, first)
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
    with ParquetColumns(path, LINKS_REQUIRED, LINKS_OPTIONAL) as parquet:
        keys = _LinkKeys(parquet)
        values = tuple(c for c in parquet.columns if c not in ("run", "time", "receiver", "sender"))
        grid, first = first_run(keys, "link", values, "links", batch_rows)
        if grid is None:
            return None
        shown = _shown_links(grid.keys.size, max_links)
        single = parquet.single_run()

        def ages():  # each run's ages, (links, instants); one run: the first run's, not read again
            if single:
                yield first["age"]
                return
            for _, _, arrays in _placed_runs(keys, "link", ("age",), "links", grid, batch_rows):
                yield arrays["age"]

        summary, n_runs = _AgeSummary(shown.size, dt), 0
        for age in ages():
            summary.add(age[shown])
            n_runs += 1
        histogram = summary.histogram()
        for age in ages():
            histogram.add_along_rows(age[shown])
        (p95,) = histogram.quantiles((0.95,))
        with np.errstate(all="ignore"):
            mean = summary.total / summary.count
        resolution = np.zeros(shown.size) if histogram.lattice else histogram.width
        age = AgeStats(mean, p95, summary.extremes.high, not histogram.lattice, resolution, summary.resets)
        return LinkSeries(grid.times, grid.keys // _LINK_SHIFT, grid.keys % _LINK_SHIFT, n_runs, first,
                          shown, age)


# --------------------------------------------------------------------------- folder metadata


def scenario_name(run_dir: Path) -> str:
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
        name = manifest.get("scenario_name") if isinstance(manifest, dict) else None
    except (OSError, ValueError):
        name = None
    return str(name) if name else run_dir.name


def settling_band(run_dir: Path) -> float | None:
    try:
        band = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8")).get("settling_band")
        band = float(band)
    except (OSError, ValueError, TypeError, AttributeError):
        return None
    return band if math.isfinite(band) and band > 0 else None


def manifest_dt(run_dir: Path) -> float | None:
    try:
        dt = float(json.loads((run_dir / "manifest.json").read_text(encoding="utf-8")).get("dt"))
    except (OSError, ValueError, TypeError, AttributeError):
        return None
    return dt if math.isfinite(dt) and dt > 0 else None


def attack_windows(run_dir: Path) -> list[tuple[float, float]]:
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text())
    except (OSError, ValueError):
        return []
    return [tuple(w) for a in manifest.get("attack_windows", []) for w in a.get("windows", [])]


def read_series(run_dir: Path) -> tuple[VehicleSeries | None, LinkSeries | None]:
    """What the platoon's figures draw, read from ``run_dir``'s Parquet files in batches:
    ``timeseries.parquet`` (required) and ``links.parquet`` (optional)."""
    run_dir = Path(run_dir)
    ts_path = run_dir / "timeseries.parquet"
    if not ts_path.is_file():
        raise InputError("not a run folder (no timeseries.parquet)", source=str(run_dir))
    vehicles = accumulate_timeseries(ts_path)
    links_path = run_dir / "links.parquet"
    links = accumulate_links(links_path, manifest_dt(run_dir)) if links_path.is_file() else None
    return vehicles, links
