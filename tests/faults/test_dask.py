"""A Dask cluster that fails the driver: a malformed, unresolvable or refusing address (exit
2 at once, one line), a scheduler with no workers (said, and waited for with the time so
far), a scheduler killed mid-sweep on a real local cluster (one line: lost, what is kept,
how to resume; the resumed campaign completes)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from tests.helpers import free_port

pytest.importorskip("distributed")
runner = CliRunner()
SWEEP = ["sweep", "lpf-trapezoid", "--vary", "network.period=0.1,0.2,0.3", "--runs", "6", "--chunk", "1",
         "--set", "simulation.duration=20", "--set", "simulation.engine=numpy"]


def env() -> dict:
    return {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}


@pytest.mark.parametrize("address,expect", [("garbage", "is not a Dask scheduler address"),
                                            ("tcp://no-such-host.invalid:8786", "cannot resolve the host"),
                                            ("tcp://127.0.0.1:PORT", "Connection refused"),
                                            ("tcp://127.0.0.1:99999", "is not a Dask scheduler address")])
def test_a_bad_scheduler_address_is_one_line_and_exit_2(address, expect, tmp_path: Path):
    address = address.replace("PORT", str(free_port()))
    result = runner.invoke(app, [*SWEEP, "--scheduler", address, "--out", str(tmp_path / "c")])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--scheduler" in lines[0] and expect in lines[0], result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_scheduler_without_workers_is_said_and_waited_for(monkeypatch):
    from distributed import LocalCluster

    from platoonlab.campaign.backends import DaskBackend

    monkeypatch.setattr(DaskBackend, "NOTICE_EVERY", 0.5)
    said: list[str] = []
    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        made: list = []
        waiting = threading.Thread(target=lambda: made.append(DaskBackend(cluster.scheduler_address, say=said.append)))
        waiting.start()
        for _ in range(600):  # hang guard only
            if len(said) >= 2:
                break
            time.sleep(0.05)
        assert len(said) >= 2 and all("has no workers; waiting for one" in s for s in said), said
        assert said[0].count(" s so far") == 1 and said[-1] != said[0]  # the count moves
        cluster.scale(1)
        waiting.join(timeout=120)
        assert made and "1 workers" in made[0].description
        made[0].close()


@pytest.mark.slow
def test_the_scheduler_killed_mid_sweep_is_one_line_and_the_same_command_resumes(tmp_path: Path, dask_cluster):
    cluster = dask_cluster(workers=1)
    out = tmp_path / "c"
    proc = subprocess.Popen([sys.executable, "-m", "platoonlab", *SWEEP, "--scheduler", cluster.address, "--out",
                             str(out)], env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(6000):  # hang guard only
        done = len(list((out / "units").glob("p*.parquet"))) if (out / "units").is_dir() else 0
        if done >= 2 or proc.poll() is not None:
            break
        time.sleep(0.02)
    os.killpg(cluster.scheduler.pid, signal.SIGKILL)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 2, stderr
    errors = [line for line in stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in stderr, stderr
    line = errors[0]
    assert "lost the Dask scheduler" in line and "finished units of 18 are kept in" in line, line
    assert "run the same command again to resume" in line
    kept = len(list((out / "units").glob("p*.parquet")))
    assert 2 <= kept < 18
    again = runner.invoke(app, [*SWEEP, "--jobs", "1", "--out", str(out)])
    assert again.exit_code == 0 and f"{18 - kept} units run, {kept} already done" in again.stdout, again.output
