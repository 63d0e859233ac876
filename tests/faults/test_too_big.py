"""Jobs too big are refused up front, with their figures, before anything sized by the
scenario is built or allocated: every kind, the DMPC horizon and the sweep (its units, its
work, its disk). And what is not used is not allocated (the disturbance array)."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import platoonlab.scenario.build as build
from platoonlab.cli import app
from platoonlab.scenario.load import load

runner = CliRunner()


def refused(args: list[str], *expect: str) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for part in expect:
        assert part in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def no_build(monkeypatch):
    """Any build of a platoon model fails the test: the refusal must come before it."""
    def forbidden(*args, **kwargs):
        raise AssertionError("the model was built before the job was refused")

    monkeypatch.setattr(build, "build_model", forbidden)


@pytest.mark.parametrize("command", ["run", "validate"])
def test_a_platoon_too_long_for_memory_is_refused_before_its_model_is_built(command, no_build, tmp_path: Path):
    out = ["--out", str(tmp_path / "r")] if command == "run" else []
    line = refused([command, "lpf-trapezoid", "--set", "platoon.followers=2000", "--set", "simulation.duration=1e5",
                    *out], "simulation", "2001 vehicles over 10,000,000 steps", "GiB of memory", "available")
    assert "MemoryError" not in line
    assert list(tmp_path.iterdir()) == []


def test_a_job_beyond_the_work_bound_is_refused_with_its_figures(no_build, tmp_path: Path):
    refused(["run", "lpf-trapezoid", "--set", "runs=1000000000", "--out", str(tmp_path / "r")],
            "runs", "vehicle-steps", "1,000,000,000 runs x 10,000 steps x 8 vehicles", "PLATOONLAB_MAX_WORK")
    assert list(tmp_path.iterdir()) == []


def test_a_junction_with_a_billion_runs_is_refused(tmp_path: Path):
    refused(["run", "junction-seed-5g", "--set", "runs=1000000000", "--out", str(tmp_path / "r")], "runs",
            "vehicle-steps")


def test_a_junction_whose_runs_cannot_all_be_held_is_refused(tmp_path: Path):
    refused(["run", "junction-seed-5g", "--set", "runs=1000000", "--out", str(tmp_path / "r")], "runs",
            "held in memory together", "GiB of memory")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("horizon", ["1000000", "100000"])
def test_a_dmpc_horizon_too_long_is_refused_before_any_matrix(horizon, tmp_path: Path):
    refused(["run", "dmpc-paper", "--set", f"controller.horizon={horizon}", "--set", "simulation.duration=4000",
             "--out", str(tmp_path / "r")], "controller.horizon", f"a horizon of {horizon} periods needs",
            "of prediction matrices")


SWEEP = ["sweep", "lpf-trapezoid", "--vary", "network.period=0.1,0.2", "--jobs", "1"]


def test_a_sweep_of_too_many_units_is_refused_before_they_are_made(tmp_path: Path):
    refused([*SWEEP, "--runs", "1000000000", "--out", str(tmp_path / "c")], "--runs", "20,000,000 units")
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_of_too_many_points_is_refused_before_they_are_made(tmp_path: Path):
    values = ",".join(str(0.01 * k) for k in range(1, 501))
    refused(["sweep", "lpf-trapezoid", "--vary", f"network.period={values}", "--vary", f"leader.v_cruise={values}",
             "--out", str(tmp_path / "c")], "--vary", "250,000 points")


def test_a_sweep_whose_time_series_do_not_fit_on_the_disk_is_refused_before_its_first_unit(tmp_path: Path):
    refused([*SWEEP, "--runs", "100000", "--timeseries", "0.01", "--out", str(tmp_path / "c")], "--out",
            "would take", "GiB on the disk", "is free")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("period", ["nan", "inf", "-1"])
def test_a_sweep_time_series_period_must_be_a_positive_number(period, tmp_path: Path):
    refused([*SWEEP, "--runs", "2", "--timeseries", period, "--out", str(tmp_path / "c")], "--timeseries")


def test_a_memory_error_the_estimates_missed_is_one_line_and_exit_2(monkeypatch, tmp_path: Path):
    import platoonlab.run.pipeline as pipeline

    def exhausted(*args, **kwargs):
        raise MemoryError("Unable to allocate 149. GiB for an array with shape (10000001, 2001)")

    monkeypatch.setattr(pipeline, "check_scenario", exhausted)
    refused(["run", "lpf-trapezoid", "--out", str(tmp_path / "r")], "not enough memory", "149. GiB")
    assert list(tmp_path.iterdir()) == []


def test_no_disturbance_allocates_no_disturbance_array():
    # 200 followers over 2000 s: a (200001, 201) float array would be 322 MB.
    loaded = load("lpf-trapezoid", ["platoon.followers=200", "simulation.duration=2000"])
    tracemalloc.start()
    try:
        model = build.build_model(loaded)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    w = model.disturbance
    assert w.shape == (model.grid.n_steps + 1, 201) and not w.any()
    assert peak < 100 * 2**20, peak


def test_a_disturbance_still_enters_the_array():
    loaded = load("lpf-trapezoid", ['disturbances=[{type="constant", vehicles=[2], value=0.5}]'])
    w = build.build_model(loaded).disturbance
    assert np.all(w[:, 2] == 0.5) and not np.delete(w, 2, axis=1).any()
