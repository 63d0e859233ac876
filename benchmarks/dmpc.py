"""DMPC solve times: the fast path (condensed QP, DAQP, exact terminal set) against the cvxpy reference.

    python benchmarks/dmpc.py [--duration 20] [--repeat 5] [--out benchmarks/results/dmpc.json]

The paper example of Yan et al. 2020, Section 5.1 (built-in ``dmpc-paper``: 6 vehicles, 5
followers, T = 0.1 s, N = 20; jerk bound per step), here without delays (every period is an
optimization instant), 20 s, run on the platoon controller with ``controller.solver =
"fast"`` and ``"cvxpy"`` (cvxpy + Clarabel, the tests' reference) in the same process. Per-
solve time is the wall time of one follower's ``solve`` call; periods where a follower is in
its terminal set (terminal law, no solve) are not solves. The whole-example wall time is the
engine's simulation (the controller's rollouts, leader plans and solves), without the build.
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
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

NO_DELAY = 'network.delay={ type = "constant", value = 0.0 }'


def paper(solver: str, duration: float):
    return build_model(load("dmpc-paper", [NO_DELAY, f"controller.solver={solver}",
                                           f"simulation.duration={duration}"]))


def measure(solver: str, duration: float, repeat: int):
    walls, times, last = [], [], None
    for _ in range(repeat):
        model = paper(solver, duration)
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = simulate(model, run_keys(0, 1))
        walls.append(time.perf_counter() - start)
        times.extend(model.controller.solve_times)
        last = (model.controller, result)
    controller, result = last
    times = np.array(times)
    rec = result.vehicle_records
    return {
        "solver": solver, "repeat": repeat, "wall_s": statistics.median(walls), "wall_all_s": walls,
        "solves_per_run": int(rec["dmpc_solves"][-1, 0, 1:].sum()),
        "solve_median_us": float(np.median(times) * 1e6), "solve_p99_us": float(np.percentile(times, 99) * 1e6),
        "solve_max_us": float(times.max() * 1e6),
        "fallbacks": int(sum(rec[k][-1, 0, 1:].sum() for k in ("dmpc_relaxed", "dmpc_shifted", "dmpc_terminal_law"))),
        "outcomes": {f"{k[0]}/{k[1]}": v for k, v in sorted(controller.outcomes.items())},
    }, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="[s]")
    parser.add_argument("--repeat", type=int, default=5, help="runs of the fast path (median wall)")
    parser.add_argument("--repeat-cvxpy", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "dmpc.json")
    args = parser.parse_args()

    measure("fast", 0.3, 1)  # warm-up (imports, caches)
    measure("cvxpy", 0.2, 1)  # (two steps: a run needs at least two)
    fast, run_fast = measure("fast", args.duration, args.repeat)
    ref, run_ref = measure("cvxpy", args.duration, args.repeat_cvxpy)
    agreement = float(np.abs(run_fast.states[..., :3] - run_ref.states[..., :3]).max())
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
        "machine": platform.machine(), "cpus": os.cpu_count(), "followers": 5, "duration": args.duration,
        "date": time.strftime("%Y-%m-%d"), "fast": fast, "cvxpy": ref, "ratio_cvxpy_over_fast": ratio,
        "max_state_difference": agreement}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
