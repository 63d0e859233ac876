"""Safety figures (issue 28): collision runs over a campaign of seeds, with and without the
graceful degradation (acc-ramp fallback) and the safety envelope.

    .venv/bin/python benchmarks/safety.py [--runs 100] [--out benchmarks/results/safety.json]

Junction rows (--junction-runs): conflicts (two conflicting vehicles in the CA at once),
the smallest time between one vehicle leaving the CA and the next entering, the vehicles
that cleared the CA within the run, the mean time at which a vehicle leaves the CA (no
uncoordinated baseline is run, so no travel-time delay).

Each platoon row: the built-in (with its overrides), runs (seeds seed .. seed + runs - 1 of the
scenario's seed), the runs with at least one collision, the collision events, the smallest
bumper gap over every run and step, and the peak follower deceleration (recorded states).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from platoonlab.core.rng import run_keys
from platoonlab.engine import simulate
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

ENVELOPE = 'safety={envelope="stopping-distance"}'
CASES = [
    ("cacc-braking-lossy", []),
    ("cacc-degradation-braking", []),
    ("cacc-braking-lossy", [ENVELOPE]),
    ("resilient-sinusoid-braking-lpf", []),
    ("resilient-sinusoid-braking-lpf-envelope", []),
]
JUNCTION = ["junction-stale", "junction-stale-guard"]  # conflicts instead of collisions; no baseline runs


def measure(name: str, overrides: list[str], runs: int) -> dict:
    loaded = load(name, overrides)
    start = time.perf_counter()
    result = simulate(build_model(loaded), run_keys(loaded.scenario.seed, runs))
    wall = time.perf_counter() - start
    return {"scenario": name, "overrides": overrides, "runs": runs, "engine": result.engine,
            "collision_runs": len({e.run for e in result.collisions}), "collisions": len(result.collisions),
            "min_gap": float(result.min_gap.min()),
            "peak_decel": float(-result.states[..., 1:, 2].min()), "wall_s": wall}


def measure_junction(name: str, runs: int) -> dict:
    from platoonlab.junction.run import execute_junction

    start = time.perf_counter()
    out = execute_junction(load(name, [f"runs={runs}", "baseline=false"]))
    m = out.metrics["overall"]
    return {"scenario": name, "runs": runs, "conflicts": m["conflicts"], "min_crossing_gap": m["min_crossing_gap"],
            "min_conflicting_gap": min_conflicting_gap(out.results), "cleared": m["cleared"],
            "mean_exit": mean_exit(out.results), "wall_s": time.perf_counter() - start}


def mean_exit(results) -> float:
    """Mean time [s] at which a vehicle leaves the CA (the guard's cost: its waits)."""
    import numpy as np

    from platoonlab.junction.metrics import occupancy

    return float(np.nanmean(np.concatenate([occupancy(res)[..., 1].ravel() for res in results])))


def min_conflicting_gap(results) -> float:
    """Smallest time [s] between one vehicle leaving the CA and a conflicting one entering
    (negative: both inside at once); the metrics' min crossing gap counts every pair."""
    import numpy as np

    from platoonlab.junction.geometry import conflict_table
    from platoonlab.junction.metrics import occupancy

    gaps = []
    for res in results:
        table = conflict_table([v.route for v in res.vehicles])
        for occ in occupancy(res):
            i, k = np.nonzero(np.triu(table, 1))
            gap = np.maximum(occ[k, 0] - occ[i, 1], occ[i, 0] - occ[k, 1])
            gaps.append(np.nanmin(gap) if np.isfinite(gap).any() else np.inf)
    return float(min(gaps))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--junction-runs", type=int, default=100, help="0: skip the junction (slow: numpy loop)")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "safety.json")
    args = parser.parse_args()
    rows = []
    print("| scenario | overrides | runs | collision runs | events | min gap [m] | peak decel [m/s^2] | wall [s] |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name, overrides in CASES:
        row = measure(name, overrides, args.runs)
        rows.append(row)
        print(f"| {name} | {' '.join(overrides)} | {row['runs']} | {row['collision_runs']} | {row['collisions']} | "
              f"{row['min_gap']:.2f} | {row['peak_decel']:.2f} | {row['wall_s']:.1f} |", flush=True)
    if args.junction_runs:
        print("\n| scenario | runs | conflicts | min gap, conflicting pairs [s] | min gap, any pair [s] | vehicles cleared "
              "| mean CA exit [s] | wall [s] |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name in JUNCTION if args.junction_runs else []:
        row = measure_junction(name, args.junction_runs)
        rows.append(row)
        print(f"| {name} | {row['runs']} | {row['conflicts']} | {row['min_conflicting_gap']:.2f} | "
              f"{row['min_crossing_gap']:.2f} | {row['cleared']} of {16 * row['runs']} | {row['mean_exit']:.1f} | "
              f"{row['wall_s']:.0f} |", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
