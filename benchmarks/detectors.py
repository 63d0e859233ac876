"""The predictive detector's run against the seed detector's (Algorithm 1), both on the
compiled tick (issue 25: within 3x).

    .venv/bin/python benchmarks/detectors.py [--repeat 21] [--batch 100] [--numpy-repeat 3]

Cases, the reference (``resilient-manoeuvre-nominal-lpf-seed``: Algorithm 1) and the measured
(``resilient-manoeuvre-nominal-lpf``: the predictive detector) on the same platoon,
manoeuvre and network (8 vehicles, L-P-F, 10 Hz beacons, 10 % loss, 100 s at dt = 0.01 s):

- one run, simulation alone, on one core (engines.one_core);
- a batch of ``--batch`` runs over every core this process may use;
- one run of each on the numpy engine, which runs the same detector code through
  ``PredictiveResilientConsensus.detect`` (a figure of the slower path, not a target).

Timings alternate reference and measured call by call so that both medians come from the
same minutes of a machine whose speed changes; the ratio is the figure to read.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

from engines import environment, one_core, simulation

SEED, PREDICTIVE = "resilient-manoeuvre-nominal-lpf-seed", "resilient-manoeuvre-nominal-lpf"
RESULTS = Path(__file__).resolve().parent / "results" / "detectors.json"


def paired_medians(reference, measured, repeat: int) -> tuple[float, float]:
    """Median wall times [s] of ``reference()`` and ``measured()``, called in turn after one
    warm-up call each."""
    reference()
    measured()
    times = ([], [])
    for _ in range(repeat):
        for fn, out in zip((reference, measured), times):
            start = time.perf_counter()
            fn()
            out.append(time.perf_counter() - start)
    return statistics.median(times[0]), statistics.median(times[1])


def case(label: str, runs: int, engine: str, repeat: int, pin: bool) -> dict:
    overrides = [f"runs={runs}"]
    seed, _ = simulation(SEED, overrides, engine)
    predictive, _ = simulation(PREDICTIVE, overrides, engine)
    if pin:
        with one_core():
            ref, meas = paired_medians(seed, predictive, repeat)
    else:
        ref, meas = paired_medians(seed, predictive, repeat)
    row = {"case": label, "engine": engine, "runs": runs, "repeat": repeat, "seed_s": ref, "predictive_s": meas,
           "ratio": meas / ref}
    print(f"| {label} | {engine} | {runs} | {ref * 1e3:.2f} | {meas * 1e3:.2f} | {meas / ref:.2f} |", flush=True)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21)
    parser.add_argument("--batch", type=int, default=100)
    parser.add_argument("--numpy-repeat", type=int, default=3)
    args = parser.parse_args()
    env = environment()
    print(f"load average (1 min) at the start: {env['load_average_1min']}")
    print("| case | engine | runs | seed detector [ms] | predictive detector [ms] | ratio |")
    print("|---|---|---:|---:|---:|---:|")
    rows = [case("one run, one core", 1, "compiled", args.repeat, pin=True),
            case(f"batch of {args.batch}, every core", args.batch, "compiled", max(3, args.repeat // 4), pin=False),
            case("one run, one core", 1, "numpy", args.numpy_repeat, pin=True)]
    env["load_average_1min_end"] = round(os.getloadavg()[0], 2)
    RESULTS.write_text(json.dumps({"environment": env, "rows": rows}, indent=2) + "\n")
    print(f"load average (1 min) at the end: {env['load_average_1min_end']}; written {RESULTS}")


if __name__ == "__main__":
    main()
