"""Simulated vehicle-steps per wall second: platoonlab single run and batch, SUMO beside it.

    python benchmarks/throughput.py [--batch 1000] [--repeat 5] [--out benchmarks/results/throughput.json]

The scenario is the built-in 8-vehicle L-P-F trapezoid (100 s, dt = 0.01 s, beacons at
10 Hz with random latency). The single run records every step; the batch records every
0.1 s. SUMO (eclipse-sumo + libsumo, the [sumo] extra) runs the same platoon in the same
process as the reference, logging every 0.1 s; without it that row is skipped.
"""

from __future__ import annotations

import os

# One core: the figures are per core (BLAS must not spread the small products over threads).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import platoonlab
from platoonlab.run.runner import execute
from platoonlab.scenario.load import load


def timed(fn, repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "throughput.json")
    args = parser.parse_args()

    single = load("lpf-trapezoid")
    n = single.scenario.platoon.followers + 1
    steps = int(round(single.scenario.simulation.duration / single.scenario.simulation.dt))
    execute(single)  # warm-up (imports, caches)
    rows = {}
    t_single = timed(lambda: execute(single), args.repeat)
    rows["platoonlab single run (full recording)"] = (statistics.median(t_single), 1)
    batch = load("lpf-trapezoid", [f"runs={args.batch}", "simulation.record_period=0.1"])
    t_batch = timed(lambda: execute(batch), max(1, args.repeat // 2))
    rows[f"platoonlab batch of {args.batch} (recording every 0.1 s)"] = (statistics.median(t_batch), args.batch)

    try:
        from sumo_reference import run_sumo

        model = execute(single).model
        t_sumo = [run_sumo(n, 100.0, 0.01, 10, model.leader_speed) for _ in range(args.repeat)]
        rows["SUMO 1.28 via libsumo, CC model (logging every 0.1 s)"] = (statistics.median(t_sumo), 1)
    except ImportError as exc:
        print(f"SUMO reference skipped: {exc}")

    sumo_key = next((k for k in rows if k.startswith("SUMO")), None)
    print(f"{'case':<58} {'wall [s]':>9} {'veh-steps/s':>13} {'vs SUMO':>8}")
    results = []
    for name, (wall, runs) in rows.items():
        rate = runs * n * steps / wall
        ratio = rows[sumo_key][0] / wall * runs if sumo_key else None
        results.append({"case": name, "wall_s": wall, "runs": runs, "vehicle_steps_per_s": rate,
                        "throughput_vs_sumo": ratio})
        print(f"{name:<58} {wall:>9.3f} {rate:>13.3e} {ratio if ratio else float('nan'):>8.1f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "platoonlab": platoonlab.__version__, "python": platform.python_version(), "numpy": np.__version__,
        "machine": platform.machine(), "cpus": os.cpu_count(), "vehicles": n, "steps": steps,
        "date": time.strftime("%Y-%m-%d"), "results": results}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
