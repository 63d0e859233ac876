"""The platoon plots read run folders in bounded memory: what they accumulate over runs
(checked against numpy on the arrays written), memory that does not grow with the number
of runs, byte-identical re-rendering, and errors for broken files."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.core.errors import InputError
from platoonlab.report.plots import write_plots
from platoonlab.report.reduce import (AGE_BINS, ENVELOPE_QUANTITIES, SKETCH_BINS, accumulate_links,
                                      accumulate_timeseries)

from .folders import DT, link_arrays, lpf_links, vehicle_arrays, write_folder, write_links, write_timeseries


def _nan_quantiles(values: np.ndarray, q: float, axis: int = 0) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN cells (the leader's spacing error)
        return np.nanpercentile(values, q, axis=axis)


def _nan_extremes(values: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmin(values, axis=axis), np.nanmax(values, axis=axis)


def _assert_within(got: np.ndarray, exact: np.ndarray, tolerance: np.ndarray) -> None:
    """``got`` is NaN exactly where ``exact`` is, and elsewhere within ``tolerance``."""
    np.testing.assert_array_equal(np.isnan(got), np.isnan(exact))
    finite = ~np.isnan(exact)
    error = np.abs(got[finite] - exact[finite])
    allowed = tolerance[finite] * (1 + 1e-9) + 1e-12  # float rounding of the bin edges
    assert (error <= allowed).all(), f"worst error {np.max(error - allowed):.3g} beyond the bin width"


# --------------------------------------------------------------------------- accumulation vs numpy


def test_run_0_min_max_and_percentiles_over_runs_match_numpy(tmp_path):
    runs, steps, n = 9, 60, 4
    time, columns = vehicle_arrays(runs, steps, n, seed=5)
    columns["speed"][3, 20:30, 1] = np.nan  # a stretch without values in one run
    missing = np.zeros((runs, steps, n), dtype=bool)
    missing[6, 10:40, 2] = True  # rows absent from the file: that run is scattered, not reshaped
    for values in columns.values():
        values[missing] = np.nan
    path = tmp_path / "timeseries.parquet"
    write_timeseries(path, time, columns, drop=missing)

    series = accumulate_timeseries(path, batch_rows=37)  # batches cut runs at arbitrary rows

    assert series.n_runs == runs
    np.testing.assert_array_equal(series.times, time)
    np.testing.assert_array_equal(series.vehicles, np.arange(n))
    for name, values in columns.items():
        np.testing.assert_array_equal(series.first_run[name], values[0].T)
    assert set(series.bands) == set(ENVELOPE_QUANTITIES)
    for name in ENVELOPE_QUANTITIES:
        band, values = series.bands[name], columns[name]
        low, high = _nan_extremes(values)
        np.testing.assert_array_equal(band.low, low.T)
        np.testing.assert_array_equal(band.high, high.T)
        width = (high - low).T / SKETCH_BINS
        _assert_within(band.p5, _nan_quantiles(values, 5).T, width)
        _assert_within(band.median, _nan_quantiles(values, 50).T, width)
        _assert_within(band.p95, _nan_quantiles(values, 95).T, width)


def test_percentiles_over_many_runs_stay_within_one_bin(tmp_path):
    runs, steps, n = 300, 7, 3
    time, columns = vehicle_arrays(runs, steps, n, seed=11)
    rng = np.random.default_rng(2)
    columns["speed"] = rng.standard_t(3, (runs, steps, n))  # heavy tails: p5/p95 far inside min/max
    path = tmp_path / "timeseries.parquet"
    write_timeseries(path, time, columns)

    band = accumulate_timeseries(path, batch_rows=1000).bands["speed"]

    values = columns["speed"]
    low, high = values.min(axis=0), values.max(axis=0)
    width = (high - low).T / SKETCH_BINS
    for got, q in ((band.p5, 5), (band.median, 50), (band.p95, 95)):
        exact = np.percentile(values, q, axis=0).T
        _assert_within(got, exact, width)
        assert (np.abs(got - exact) < 0.1 * (high - low).T).all()  # far closer than the spread itself


def test_two_runs_give_exact_percentiles(tmp_path):
    """With two runs every percentile interpolates between the min and the max, both exact."""
    time, columns = vehicle_arrays(2, 40, 3, seed=8)
    path = tmp_path / "timeseries.parquet"
    write_timeseries(path, time, columns)

    band = accumulate_timeseries(path).bands["speed"]

    for got, q in ((band.p5, 5), (band.median, 50), (band.p95, 95)):
        np.testing.assert_allclose(got, np.percentile(columns["speed"], q, axis=0).T, rtol=1e-12, atol=0)


def test_one_run_has_no_bands(tmp_path):
    time, columns = vehicle_arrays(1, 30, 3, seed=1)
    path = tmp_path / "timeseries.parquet"
    write_timeseries(path, time, columns)

    series = accumulate_timeseries(path)

    assert series.n_runs == 1 and series.bands == {}
    np.testing.assert_array_equal(series.first_run["position"], columns["position"][0].T)


def _age_per_link(age: np.ndarray) -> np.ndarray:
    """(B, R, E) -> (E, B * R): every run's and instant's age of each link."""
    return age.transpose(2, 0, 1).reshape(age.shape[2], -1)


def test_age_statistics_on_the_dt_lattice_are_exact(tmp_path):
    folder = write_folder(tmp_path / "f", runs=5, steps=300, n=4, on_lattice=True)

    links = accumulate_links(folder.path / "links.parquet", dt=DT, batch_rows=101)

    age = folder.link["age"]
    flat = _age_per_link(age)
    assert links.n_runs == 5 and not links.age.p95_binned
    np.testing.assert_array_equal(links.receivers, folder.receivers)
    np.testing.assert_array_equal(links.senders, folder.senders)
    np.testing.assert_array_equal(links.shown, np.arange(folder.receivers.size))
    np.testing.assert_allclose(links.age.p95, np.percentile(flat, 95, axis=1), rtol=0, atol=1e-12)
    np.testing.assert_allclose(links.age.mean, flat.mean(axis=1), rtol=1e-12)
    np.testing.assert_array_equal(links.age.max, flat.max(axis=1))
    np.testing.assert_array_equal(links.first_run["age"], age[0].T)
    np.testing.assert_array_equal(links.first_run["rho"], folder.link["rho"][0].T)


def test_age_p95_off_the_lattice_is_binned_within_one_bin(tmp_path):
    folder = write_folder(tmp_path / "f", runs=4, steps=250, n=4, on_lattice=False)

    links = accumulate_links(folder.path / "links.parquet", dt=DT, batch_rows=333)

    flat = _age_per_link(folder.link["age"])
    assert links.age.p95_binned
    width = (flat.max(axis=1) - flat.min(axis=1)) / AGE_BINS
    _assert_within(links.age.p95, np.percentile(flat, 95, axis=1), width)
    np.testing.assert_array_equal(links.age.max, flat.max(axis=1))


def test_age_statistics_cover_only_the_shown_links(tmp_path):
    time = np.arange(50) * DT
    receivers, senders = lpf_links(6)  # 9 links
    columns = link_arrays(3, time.size, receivers.size, seed=4)
    path = tmp_path / "links.parquet"
    write_links(path, time, receivers, senders, columns)

    links = accumulate_links(path, dt=DT, max_links=4)

    np.testing.assert_array_equal(links.shown, [0, 3, 5, 8])  # evenly spread over the 9
    flat = _age_per_link(columns["age"])[links.shown]
    np.testing.assert_array_equal(links.age.max, flat.max(axis=1))
    np.testing.assert_allclose(links.age.p95, np.percentile(flat, 95, axis=1), rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- memory


def _traced_peak(action) -> int:
    """Peak bytes traced (numpy reports its buffers to tracemalloc) while ``action`` runs."""
    tracemalloc.start()
    try:
        action()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.slow  # ~10 s: matplotlib runs several times slower while traced
def test_peak_memory_does_not_grow_with_the_number_of_runs(tmp_path):
    steps, n = 2001, 6
    folders = {runs: write_folder(tmp_path / f"b{runs}", runs, steps, n, seed=runs) for runs in (8, 64)}
    write_plots(write_folder(tmp_path / "warm-up", 2, 50, n).path)  # imports, fonts, caches: not measured

    accumulate = {runs: _traced_peak(lambda f=f: (accumulate_timeseries(f.path / "timeseries.parquet"),
                                                  accumulate_links(f.path / "links.parquet", DT)))
                  for runs, f in folders.items()}
    plotting = {runs: _traced_peak(lambda f=f: write_plots(f.path)) for runs, f in folders.items()}

    one_column_of_64_runs = 64 * steps * n * 8  # bytes: what reading whole columns would cost per column
    assert accumulate[64] < 1.3 * accumulate[8], accumulate
    assert plotting[64] < 1.3 * plotting[8], plotting
    assert plotting[64] - plotting[8] < one_column_of_64_runs / 4, plotting


# --------------------------------------------------------------------------- rendering


def test_rerendering_a_folder_gives_byte_identical_pngs(tmp_path):
    folder = write_folder(tmp_path / "f", runs=3, steps=400, n=5)

    first = {p.name: p.read_bytes() for p in write_plots(folder.path)}
    second = {p.name: p.read_bytes() for p in write_plots(folder.path)}

    assert {"positions.png", "spacing_errors.png", "speeds.png", "accelerations.png", "gains.png",
            "information_age.png"} <= set(first)
    assert first.keys() == second.keys()
    assert all(first[name] == second[name] for name in first), [n for n in first if first[n] != second[n]]


def test_without_links_parquet_only_the_vehicle_plots_are_drawn(tmp_path):
    folder = write_folder(tmp_path / "f", runs=2, steps=100, n=3)
    (folder.path / "links.parquet").unlink()

    names = {p.name for p in write_plots(folder.path)}

    assert names == {"positions.png", "spacing_errors.png", "speeds.png", "accelerations.png"}


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("file", "column"), [("timeseries.parquet", "position"),
                                              ("timeseries.parquet", "spacing_error"),
                                              ("links.parquet", "age")])
def test_a_missing_column_raises_input_error_naming_file_and_column(tmp_path, file, column):
    folder = write_folder(tmp_path / "f", runs=2, steps=50, n=3)
    path = folder.path / file
    pq.write_table(pq.read_table(path).drop_columns([column]), path)

    with pytest.raises(InputError) as error:
        write_plots(folder.path)

    assert file in str(error.value) and repr(column) in str(error.value)
    assert not (folder.path / "plots").exists(), "plots drawn before the error"


def test_an_unreadable_parquet_file_raises_input_error_naming_it(tmp_path):
    folder = write_folder(tmp_path / "f", runs=2, steps=50, n=3)
    (folder.path / "links.parquet").write_bytes(b"not parquet at all")

    with pytest.raises(InputError, match="links.parquet: cannot read parquet file"):
        write_plots(folder.path)


def test_a_truncated_parquet_file_raises_input_error_naming_it(tmp_path):
    folder = write_folder(tmp_path / "f", runs=3, steps=400, n=4)
    path = folder.path / "timeseries.parquet"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] + data[-8:])  # the footer survives, pages do not

    with pytest.raises(InputError, match="timeseries.parquet: cannot read parquet file"):
        write_plots(folder.path)


def test_rows_not_ordered_by_run_are_refused(tmp_path):
    folder = write_folder(tmp_path / "f", runs=3, steps=20, n=3)
    path = folder.path / "timeseries.parquet"
    table = pq.read_table(path)
    pq.write_table(table.take(pa.array(np.argsort(-table.column("run").to_numpy(), kind="stable"))), path)

    with pytest.raises(InputError, match="not ordered by run"):
        write_plots(folder.path)


def test_report_command_exits_2_on_a_missing_column(tmp_path):
    folder = write_folder(tmp_path / "f", runs=2, steps=50, n=3)
    path = folder.path / "timeseries.parquet"
    pq.write_table(pq.read_table(path).drop_columns(["speed"]), path)

    result = CliRunner().invoke(app, ["report", str(folder.path)])

    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "timeseries.parquet" in lines[0] and "'speed'" in lines[0], result.stderr
