"""DMPC solve times: the fast path (condensed QP, DAQP, exact terminal set) against the cvxpy reference.

    python benchmarks/dmpc.py [--steps 200] [--repeat 5] [--out benchmarks/results/dmpc.json]

The paper example of Yan et al. 2020, Section 5.1 (6 vehicles, 5 followers, T = 0.1 s,
N = 20; jerk bound read per step, the reading under which the paper's start is feasible),
200 steps = 20 s, run with ``solver="fast"`` and with ``solver="cvxpy"`` (cvxpy + Clarabel,
the tests' reference) in the same process. Per-solve time is the wall time of one
follower's ``solve`` call (data update, solve, trajectory); steps where a follower is in
its terminal set (terminal law, no solve) are not solves. The whole-example wall time
includes model set-up, the terminal ingredients and the rollouts.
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
import warnings
from pathlib import Path

import numpy as np

import platoonlab
from platoonlab.control.dmpc.simulate import paper_example


def measure(solver: str, steps: int, repeat: int):
    walls, runs = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = paper_example(steps=steps, jerk_per_step=True, solver=solver)
        walls.append(time.perf_counter() - start)
        runs.append(run)
    times = np.concatenate([r.solve_time[np.isfinite(r.solve_time)] for r in runs])
    last = runs[-1]
    return {
        "solver": solver, "repeat": repeat, "wall_s": statistics.median(walls), "wall_all_s": walls,
        "solves_per_run": int(np.isfinite(last.solve_time).sum()),
        "solve_median_us": float(np.median(times) * 1e6), "solve_p99_us": float(np.percentile(times, 99) * 1e6),
        "solve_max_us": float(times.max() * 1e6), "fallbacks": last.fallbacks,
        "outcomes": {f"{k[0]}/{k[1]}": v for k, v in sorted(last.outcomes.items())},
    }, last


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=5, help="runs of the fast path (median wall)")
    parser.add_argument("--repeat-cvxpy", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "dmpc.json")
    args = parser.parse_args()

    paper_example(steps=3, solver="fast")  # warm-up (imports, caches)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        paper_example(steps=1, solver="cvxpy")
    fast, run_fast = measure("fast", args.steps, args.repeat)
    ref, run_ref = measure("cvxpy", args.steps, args.repeat_cvxpy)
    agreement = float(np.abs(run_fast.states - run_ref.states).max())
    ratio = {"wall": ref["wall_s"] / fast["wall_s"], "solve_median": ref["solve_median_us"] / fast["solve_median_us"],
             "solve_p99": ref["solve_p99_us"] / fast["solve_p99_us"]}
    print(f"{'solver':<8} {'wall [s]':>9} {'solves':>7} {'median [us]':>12} {'p99 [us]':>10} {'max [us]':>10}")
    for r in (fast, ref):
        print(f"{r['solver']:<8} {r['wall_s']:>9.3f} {r['solves_per_run']:>7} {r['solve_median_us']:>12.1f} "
              f"{r['solve_p99_us']:>10.1f} {r['solve_max_us']:>10.1f}")
    print(f"ratio cvxpy/fast: wall {ratio['wall']:.0f}x, median solve {ratio['solve_median']:.0f}x, "
          f"p99 solve {ratio['solve_p99']:.0f}x; max |state difference| {agreement:.1e}")
    print("fast outcomes:", fast["outcomes"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "platoonlab": platoonlab.__version__, "python": platform.python_version(), "numpy": np.__version__,
        "machine": platform.machine(), "cpus": os.cpu_count(), "followers": 5, "steps": args.steps,
        "date": time.strftime("%Y-%m-%d"), "fast": fast, "cvxpy": ref, "ratio_cvxpy_over_fast": ratio,
        "max_state_difference": agreement}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
