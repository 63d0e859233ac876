"""Fixtures shared by test folders."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest


@dataclass
class DaskCluster:
    """A scheduler and workers, each a process in its own session (a test may kill one outright)."""

    address: str
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen] = field(default_factory=list)


def _env() -> dict:
    return {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}


@pytest.fixture
def dask_cluster(tmp_path: Path):
    """``dask_cluster(workers=N)``: a real local Dask cluster (the `dask` command's scheduler
    and N single-threaded workers) on a free port, its workers waited for; every process of it
    is killed at the end of the test."""
    pytest.importorskip("distributed")
    from tests.helpers import free_port

    procs: list[subprocess.Popen] = []
    dask = Path(sys.executable).with_name("dask")

    def spawn(*args) -> subprocess.Popen:
        proc = subprocess.Popen([str(dask), *args], env=_env(), cwd=tmp_path, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        procs.append(proc)
        return proc

    def start(workers: int = 1) -> DaskCluster:
        from distributed import Client

        address = f"tcp://127.0.0.1:{free_port()}"
        cluster = DaskCluster(address, spawn("scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                                             "--no-dashboard"))
        cluster.workers = [spawn("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name",
                                 f"w{i}") for i in range(workers)]
        with Client(address, timeout=60) as client:
            client.wait_for_workers(workers, timeout=120)
        return cluster

    try:
        yield start
    finally:
        for proc in procs:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=30)
