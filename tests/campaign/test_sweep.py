"""Campaigns end to end: the numbers do not depend on chunks, processes or machines; a
killed driver or worker loses no unit and duplicates none; every kind can be swept."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from platoonlab.campaign import build_campaign, run_campaign
from platoonlab.campaign.backends import InlineBackend, PoolBackend
from platoonlab.campaign.spec import campaign_point
from platoonlab.cli import app
from platoonlab.kinds import get_kind
from platoonlab.run.sink import DiscardSink

SHORT = ["simulation.duration=5", "leader.t_start=1.0"]
VARY = ['network.loss={type="bernoulli",p=0.0},{type="bernoulli",p=0.4}']


def units_table(folder: Path) -> pa.Table:
    """Every unit's rows, in (point, run) order."""
    files = sorted((folder / "units").glob("*.parquet"))
    return pa.concat_tables([pq.read_table(f) for f in files]).sort_by([("point", "ascending"), ("run", "ascending")])


def assert_same_units(a: Path, b: Path) -> None:
    """The same rows bit for bit (NaN where NaN)."""
    ta, tb = units_table(a), units_table(b)
    assert ta.column_names == tb.column_names
    for name in ta.column_names:
        np.testing.assert_array_equal(ta[name].to_numpy(), tb[name].to_numpy(), err_msg=name)


def summary(folder: Path) -> list[dict]:
    return pq.read_table(folder / "summary.parquet").to_pylist()


def same_numbers(a: list[dict], b: list[dict]) -> bool:
    """Equal rows, NaN equal to NaN."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        if ra.keys() != rb.keys():
            return False
        for k in ra:
            x, y = ra[k], rb[k]
            if isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y):
                continue
            if x != y:
                return False
    return True


def test_a_units_runs_are_the_runs_of_one_batch_of_its_point(tmp_path: Path):
    campaign = build_campaign("lpf-trapezoid", VARY, runs=6, chunk=4, overrides=SHORT)
    assert [(u.point, u.first, u.stop) for u in campaign.units] == [(0, 0, 4), (0, 4, 6), (1, 0, 4), (1, 4, 6)]
    result = run_campaign(campaign, tmp_path / "c", InlineBackend(), report=False)
    assert result.ran == 4 and result.skipped == 0
    table = units_table(tmp_path / "c")
    kind = get_kind("platoon")
    for p in range(2):
        loaded = campaign_point(campaign, p)
        assert loaded.scenario.seed == campaign.seeds[p] and loaded.scenario.runs == 6
        whole = kind.execute(loaded, None, DiscardSink()).per_run  # all six runs in one batch
        rows = table.filter(pa.compute.equal(table["point"], p))
        assert rows["run"].to_pylist() == list(range(6))
        for name, values in whole.items():
            np.testing.assert_array_equal(rows[name].to_numpy(), values, err_msg=name)
    rows = summary(tmp_path / "c")
    assert [r["runs"] for r in rows] == [6, 6] and all(r["missing_runs"] == 0 == r["duplicated_runs"] for r in rows)
    # Loss makes the information older: the runs with 40 % loss differ from the lossless ones.
    assert rows[0]["spacing_error_max_mean"] != rows[1]["spacing_error_max_mean"]


def test_chunks_and_processes_change_no_number(tmp_path: Path):
    one = build_campaign("lpf-trapezoid", VARY, runs=5, chunk=5, overrides=SHORT)
    run_campaign(one, tmp_path / "one", InlineBackend(), report=False)
    many = build_campaign("lpf-trapezoid", VARY, runs=5, chunk=2, overrides=SHORT)
    pool = PoolBackend(2)
    try:
        run_campaign(many, tmp_path / "many", pool, report=False)
    finally:
        pool.close()
    assert_same_units(tmp_path / "one", tmp_path / "many")
    assert same_numbers(summary(tmp_path / "one"), summary(tmp_path / "many"))


def test_the_same_command_again_resumes_and_another_grid_is_refused(tmp_path: Path):
    out = tmp_path / "c"
    args = ["sweep", "lpf-trapezoid", "--vary", "network.period=0.1,0.2", "--runs", "2", "--jobs", "1",
            "--out", str(out), "--set", SHORT[0], "--set", SHORT[1]]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    assert "2 units run, 0 already done" in first.output
    assert (out / "report.html").is_file() and (out / "summary.csv").is_file() and list((out / "plots").glob("*.png"))
    status = json.loads((out / "campaign.json").read_text())["status"]
    assert status["done"] == status["total"] == 2
    (out / "report.html").unlink()
    page = CliRunner().invoke(app, ["report", str(out)])  # a sweep folder: one line saying what redraws it
    assert page.exit_code == 2 and len(page.stderr.strip().splitlines()) == 1, page.output
    assert "a sweep folder" in page.stderr and "run the same sweep command" in page.stderr
    assert not (out / "report.html").exists()
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and "0 units run, 2 already done" in again.output, again.output
    assert (out / "report.html").is_file()  # as it said: the same command draws the page again
    other = [a if a != "network.period=0.1,0.2" else "network.period=0.1,0.3" for a in args]
    refused = CliRunner().invoke(app, other)
    assert refused.exit_code == 2 and "holds another campaign" in refused.output
    (out / "mine.txt").write_text("a user's notes")
    kept = CliRunner().invoke(app, other + ["--force"])
    assert kept.exit_code == 2 and "mine.txt" in kept.output and (out / "mine.txt").is_file()
    (out / "mine.txt").unlink()
    replaced = CliRunner().invoke(app, other + ["--force"])
    assert replaced.exit_code == 0 and "2 units run, 0 already done" in replaced.output, replaced.output
    assert [r["network.period"] for r in summary(out)] == [0.1, 0.3]


def test_time_series_are_kept_at_the_chosen_period(tmp_path: Path):
    campaign = build_campaign("lpf-trapezoid", ["network.period=0.1,0.2"], runs=2, timeseries_period=0.5,
                              overrides=SHORT)
    run_campaign(campaign, tmp_path / "c", InlineBackend(), report=False)
    files = sorted((tmp_path / "c" / "timeseries").glob("*.timeseries.parquet"))
    assert len(files) == 2
    table = pq.read_table(files[1])
    times = np.unique(table["time"].to_numpy())
    np.testing.assert_allclose(times, np.arange(0.0, 5.0 + 1e-9, 0.5), atol=1e-9)
    assert set(table["point"].to_pylist()) == {1} and set(table["run"].to_pylist()) == {0, 1}
    assert set(pq.read_table(files[1].with_name(files[1].name.replace("timeseries", "links")))["point"].to_pylist()) == {1}


def test_a_junction_campaign(tmp_path: Path):
    campaign = build_campaign("junction-random", ["control.type=virtual-platoon,uncoordinated"], runs=2,
                              overrides=["simulation.duration=20"])
    result = run_campaign(campaign, tmp_path / "j", InlineBackend())
    rows = result.rows
    assert [r["control.type"] for r in rows] == ["virtual-platoon", "uncoordinated"]
    assert all(r["runs"] == 2 and "conflicts_mean" in r and "min_crossing_gap_mean" in r for r in rows)
    assert (tmp_path / "j" / "report.html").is_file()


# ----------------------------------------------------------------------------- faults
def _env() -> dict:
    return {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}


def _wait_for_units(folder: Path, count: int, proc: subprocess.Popen, timeout: float = 300.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        done = len(list((folder / "units").glob("p*.parquet"))) if (folder / "units").is_dir() else 0
        if done >= count or proc.poll() is not None:
            return done
        time.sleep(0.02)
    raise AssertionError("the sweep made no progress")


# The numpy engine: slow enough per unit (~0.1-0.3 s) to be interrupted in the middle.
KILL_ARGS = ["lpf-trapezoid", "--vary", "network.period=0.1,0.2,0.3", "--runs", "6", "--chunk", "1",
             "--set", "simulation.duration=20", "--set", "simulation.engine=numpy"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    """KILL_ARGS's campaign run in this process, never interrupted."""
    reference = tmp_path_factory.mktemp("campaign") / "ref"
    done = CliRunner().invoke(app, ["sweep", *KILL_ARGS, "--jobs", "1", "--out", str(reference)])
    assert done.exit_code == 0, done.output
    return reference


@pytest.mark.slow
def test_kill_9_of_the_driver_then_resume_gives_the_uninterrupted_summary(tmp_path: Path, uninterrupted: Path):
    reference = uninterrupted
    out = tmp_path / "c"
    cmd = [sys.executable, "-m", "platoonlab.cli", "sweep", *KILL_ARGS, "--jobs", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    before = _wait_for_units(out, 3, proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the sweep ended before it was killed"
    assert 3 <= before < 18
    resumed = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    ran, skipped = (int(x) for x in re.search(r"(\d+) units run, (\d+) already done", resumed.stdout).groups())
    assert skipped >= before and ran + skipped == 18, resumed.stdout
    assert_same_units(out, reference)
    rows = summary(out)
    assert all(r["missing_runs"] == 0 and r["duplicated_runs"] == 0 for r in rows)
    assert same_numbers(rows, summary(reference))
    assert not list(out.rglob(".tmp-*")) and not (out / ".platoonlab-owner").exists()


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid), "-f", "spawn_main"], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


@pytest.mark.slow
def test_a_pool_worker_killed_mid_sweep_is_replaced_and_its_units_run_again(tmp_path: Path, uninterrupted: Path):
    out = tmp_path / "c"
    cmd = [sys.executable, "-m", "platoonlab.cli", "sweep", *KILL_ARGS, "--jobs", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    before = _wait_for_units(out, 2, proc)
    workers = _children(proc.pid)
    assert workers and proc.poll() is None, "the sweep ended before a worker could be killed"
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert before < 18 and "18 units run, 0 already done" in stdout, stdout
    assert_same_units(out, uninterrupted)
    assert same_numbers(summary(out), summary(uninterrupted))


@pytest.mark.slow
def test_dask_with_a_worker_killed_mid_sweep_gives_the_local_numbers(tmp_path: Path, uninterrupted: Path,
                                                                    dask_cluster):
    cluster = dask_cluster(workers=2)
    out = tmp_path / "dask"
    cmd = [sys.executable, "-m", "platoonlab.cli", "sweep", *KILL_ARGS, "--scheduler", cluster.address, "--out",
           str(out)]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    before = _wait_for_units(out, 2, proc)
    os.killpg(cluster.workers[0].pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert before < 18, "the sweep ended before the worker was killed"
    assert "on Dask at" in stdout
    assert_same_units(out, uninterrupted)  # this process's numbers (the local pool's are the same: above)
    assert same_numbers(summary(out), summary(uninterrupted))
