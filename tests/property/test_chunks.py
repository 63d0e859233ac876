"""Runs simulated and written in chunks give the same tables and metrics as one batch."""

from __future__ import annotations

import json

import pyarrow.compute as pc

import platoonlab as pl
import platoonlab.core.resources as resources
from platoonlab.platoon.kind import footprint


def _execute(name: str, overrides: list[str], monkeypatch, runs_per_chunk: int | None):
    loaded = pl.load(name, overrides)
    if runs_per_chunk is not None:  # a chunk budget that holds exactly this many runs
        per_run = footprint(pl.build_model(loaded)).memory_per_run
        monkeypatch.setattr(resources, "CHUNK_BYTES", per_run * runs_per_chunk)
    return pl.execute(loaded)


def test_chunks_of_runs_equal_one_batch(monkeypatch):
    overrides = ["runs=5", "simulation.duration=30", "attacks.0.start=10.0"]
    whole = _execute("resilient-falsification-v4-lpf-unmitigated", overrides, monkeypatch, None)
    assert whole.manifest["runs_per_chunk"] == 5
    chunked = _execute("resilient-falsification-v4-lpf-unmitigated", overrides, monkeypatch, 2)
    assert chunked.manifest["runs_per_chunk"] == 2
    for name in ("timeseries", "links"):
        a, b = whole.tables[name], chunked.tables[name]
        assert a.schema == b.schema and a.num_rows == b.num_rows
        for column in a.column_names:  # NaN-aware: the leader's gaps are null
            assert pc.all(pc.equal(a[column].fill_null(0), b[column].fill_null(0))).as_py(), column
    assert json.dumps(whole.metrics, sort_keys=True) == json.dumps(chunked.metrics, sort_keys=True)
    assert whole.metrics["detection"]["runs"] == 5 and "per_run" in whole.metrics


def test_a_lossy_monte_carlo_in_chunks_numbers_its_runs_in_order(monkeypatch):
    out = _execute("lpf-trapezoid-bernoulli", ["runs=7", "simulation.duration=5"], monkeypatch, 3)
    runs = out.tables["timeseries"]["run"].to_numpy()
    assert (runs[1:] >= runs[:-1]).all() and set(runs.tolist()) == set(range(7))
    assert len(out.metrics["per_run"]["min_gap"]) == 7
