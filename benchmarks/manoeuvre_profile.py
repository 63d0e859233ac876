"""Where the compiled manoeuvre loop's time goes (issue 28): join-back-lossy on one thread,
per run and step, against the same 5 vehicles as a fixed L-P-F CACC platoon on the
compiled engine, in the same process (alternated rounds, the median of each).

    .venv/bin/python benchmarks/manoeuvre_profile.py [--runs 100] [--repeat 5]

The tick is one kernel, so its stages cannot be timed apart by wrapping them: the rows
are differences of whole runs. "no manoeuvre" is the loop's floor (the full graph's 20
links, the radar and collision check over lanes, the message ring and inbox, every step);
the join adds the supervisor's step where it has something to do (the share of steps
with a machine not idle, from the recorded phases) and the approach and lane change.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

import numpy as np

from platoonlab.core.rng import run_keys
from platoonlab.engine import simulate as simulate_fixed
from platoonlab.manoeuvres import builtin, simulate
from platoonlab.manoeuvres.fixed import fixed_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    os.environ["PLATOONLAB_THREADS"] = "1"
    setup = builtin("join-back-lossy")
    keys = run_keys(2028, args.runs)
    model = fixed_model(setup, "compiled")
    full = fixed_model(setup, "compiled", graph="full")
    cases = {"fixed platoon, compiled engine": lambda: simulate_fixed(model, keys),
             "fixed platoon, every link's beacons": lambda: simulate_fixed(full, keys),
             "manoeuvre loop, no manoeuvre": lambda: simulate(dataclasses.replace(setup, manoeuvres=()), keys),
             "manoeuvre loop, join during the run": lambda: simulate(setup, keys)}
    busy = float(np.mean((simulate(setup, keys).phase != 0).any(axis=2)))  # also compiles
    for work in cases.values():
        work()
    times = {name: [] for name in cases}
    for _ in range(args.repeat):
        for name, work in cases.items():
            start = time.perf_counter()
            work()
            times[name].append(time.perf_counter() - start)
    wall = {name: statistics.median(t) for name, t in times.items()}
    run_steps = args.runs * (setup.n_steps + 1)
    per = {name: 1e9 * w / run_steps for name, w in wall.items()}
    fixed, graph, still, join = per.values()
    print(f"join-back-lossy, {args.runs} runs, {setup.n_steps + 1} steps, 1 thread, load "
          f"{os.getloadavg()[0]:.1f}, median of {args.repeat} alternated rounds\n")
    print("| case | wall [s] | ns per run and step | / fixed |")
    print("|---|---:|---:|---:|")
    for name in cases:
        print(f"| {name} | {wall[name]:.3f} | {per[name]:.0f} | {per[name] / fixed:.2f} |")
    print(f"\nsteps with a machine not idle: {busy:.1%}; the join's extra per such step: "
          f"{(join - still) / busy:.0f} ns; the floor's extra over the fixed platoon: {still - fixed:.0f} ns a step, "
          f"of which the full graph's beacons {graph - fixed:.0f} ns")


if __name__ == "__main__":
    main()
