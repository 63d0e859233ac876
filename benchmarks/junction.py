"""Junction figures (issue 7's note): the random-arrivals scenario over many seeds and latency bounds.

    .venv/bin/python benchmarks/junction.py [--runs 100]

For each latency bound: conflicts (target 0), the minimum crossing time gap, the mean
travel-time delay and the conflicts of the uncoordinated baseline.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from platoonlab.junction.run import execute_junction
from platoonlab.scenario.load import load


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "junction.json")
    args = parser.parse_args()
    rows = []
    print("| latency [s] | loss | runs | conflicts | min crossing gap [s] | mean delay [s] | baseline conflicts | wall [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for low, high, loss in ((0.01, 0.05, 0.05), (0.05, 0.2, 0.1), (0.2, 0.5, 0.2), (0.5, 1.0, 0.3)):
        sets = [f"runs={args.runs}", f"network.latency={{type=\"uniform\", low={low}, high={high}}}",
                f"network.loss={{type=\"bernoulli\", p={loss}}}"]
        start = time.perf_counter()
        m = execute_junction(load("junction-random", sets)).metrics["overall"]
        wall = time.perf_counter() - start
        rows.append({"latency": [low, high], "loss": loss, "runs": args.runs, **m, "wall_s": wall})
        print(f"| {low}-{high} | {loss} | {args.runs} | {m['conflicts']} | {m['min_crossing_gap']:.2f} | "
              f"{m['mean_delay']:.2f} | {m['conflicts_baseline']} | {wall:.0f} |", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
