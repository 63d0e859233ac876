"""A campaign of 10 000 runs of lpf-trapezoid (10 loss rates x 1000 seeds, per-run metrics):
wall time and runs/s on the local pool (every core) and on Dask with two local workers,
against references in the same run: one point's runs in this process alone (`--jobs 1`,
one core, the same work per run) and `platoonlab run --set runs=200` (what there was
before campaigns: one process, every run's time series written). The numpy engine's
figure comes from a smaller campaign (its runs/s is what matters).

    .venv/bin/python benchmarks/campaign.py [--points 10] [--runs 1000] [--numpy-runs 20]

Each case is a separate `platoonlab` process (start-up, checking every point, workers'
start-up and the aggregation included: what a user waits for).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent


def loss_axis(points: int) -> str:
    rates = [round(0.05 * i, 2) for i in range(points)]
    return "network.loss=" + ",".join(f'{{type="bernoulli",p={p}}}' for p in rates)


def timed(cmd: list[str]) -> tuple[float, str]:
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {proc.stderr.strip()[-400:]}")
    return wall, proc.stdout


def sweep(out: Path, points: int, runs: int, *extra: str) -> dict:
    cmd = [str(BIN / "platoonlab"), "sweep", "lpf-trapezoid", "--vary", loss_axis(points), "--runs", str(runs),
           "--out", str(out), *extra]
    wall, stdout = timed(cmd)
    units = re.search(r"in ([\d.]+) s on", stdout)
    total = points * runs
    return {"runs": total, "wall_s": round(wall, 1), "runs_per_s": round(total / wall, 1),
            "unit_phase_s": float(units.group(1)) if units else None}


def one_run_process(out: Path, runs: int) -> dict:
    """One process, one scenario of ``runs`` runs (p = 0.1), no plots: the pre-campaign way."""
    cmd = [str(BIN / "platoonlab"), "run", "lpf-trapezoid", "--set", f"runs={runs}", "--set",
           'network.loss={type="bernoulli",p=0.1}', "--no-report", "--out", str(out)]
    wall, _ = timed(cmd)
    return {"runs": runs, "wall_s": round(wall, 1), "runs_per_s": round(runs / wall, 1)}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_dask(workers: int) -> tuple[str, list[subprocess.Popen]]:
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    procs += [subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-dashboard"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
              for _ in range(workers)]
    from distributed import Client

    with Client(address, timeout=60) as client:
        client.wait_for_workers(workers, timeout=120)
    return address, procs


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=10)
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--numpy-runs", type=int, default=20)
    parser.add_argument("--no-dask", action="store_true")
    opts = parser.parse_args()
    cases = {}
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-") as tmp:
        tmp = Path(tmp)
        cases["reference: sweep of one point, this process alone (--jobs 1)"] = sweep(
            tmp / "ref", 1, opts.runs, "--jobs", "1")
        print(json.dumps(cases), flush=True)
        cases["before campaigns: `platoonlab run --set runs=200` (time series written)"] = one_run_process(
            tmp / "run", 200)
        shutil.rmtree(tmp / "run", ignore_errors=True)
        print(json.dumps(cases), flush=True)
        cases["sweep, local pool (2 processes)"] = sweep(tmp / "pool", opts.points, opts.runs)
        print(json.dumps(cases), flush=True)
        if not opts.no_dask:
            address, procs = start_dask(2)
            try:
                cases["sweep, Dask (2 local workers)"] = sweep(tmp / "dask", opts.points, opts.runs,
                                                                "--scheduler", address)
            finally:
                for p in procs:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()
            print(json.dumps(cases), flush=True)
        cases["sweep, numpy engine, local pool"] = sweep(tmp / "numpy", opts.points, opts.numpy_runs, "--set",
                                                         "simulation.engine=numpy")
        shutil.rmtree(tmp / "pool", ignore_errors=True)
    ref = cases["reference: sweep of one point, this process alone (--jobs 1)"]["runs_per_s"]
    for case in cases.values():
        case["vs_reference"] = round(case["runs_per_s"] / ref, 2)
    result = {"date": date.today().isoformat(), "load_average": os.getloadavg(),
              "scenario": "lpf-trapezoid (100 s, dt 0.01, every step recorded), bernoulli loss p in 0..0.45",
              "points": opts.points, "runs_per_point": opts.runs, "cases": cases}
    (HERE / "results" / "campaign.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
