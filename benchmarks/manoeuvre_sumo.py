"""The manoeuvre built-ins co-simulated with SUMO 1.28 (issue 28): deviations and run time.

    .venv/bin/python benchmarks/manoeuvre_sumo.py [--runs 2] [--only NAME ...]
    .venv/bin/python benchmarks/manoeuvre_sumo.py --where leave-middle

``--where NAME``: one co-simulated run of NAME, the time inside SUMO (the plant's
``advance``: the fixed accelerations set, SUMO's step with its FCD output, the states read
back) against the whole run.

Per built-in (nominal and 10 % loss), the same runs (same keys: the same beacon losses)
three ways: platoonlab's loop as shipped (the exact lag model, ZOH), the loop on SUMO's CC
vehicle update (``sumo_update``: the same command path, engine and Euler step as SUMO),
and co-simulated (platoonlab decides, SUMO moves the vehicles: manoeuvres/sumo.py).
Reported: the largest |position| and |speed| difference SUMO vs the loop on SUMO's update
(and vs the shipped loop), the largest lateral difference (eq. 5 bounds it by 0.14675 W
when both changes start at the same step), SUMO's lane index against the native lane,
completions and the largest duration difference, SUMO's own collision check; and the wall
time of one run in SUMO against one run of the shipped loop, alternated run by run in
this process (the ratio is what counts under load).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from platoonlab.core.history import POS
from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import NAMES, builtin, simulate
from platoonlab.manoeuvres.sumo import cosimulate_one, joined, stack, sumo_update
from platoonlab.manoeuvres.sumo_compare import deviations

SEED = 2028


def one(name: str, runs: int) -> dict:
    setup = builtin(name)
    keys = run_keys(SEED, runs)
    shipped, cosims, wall_native, wall_sumo = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-") as tmp:
        for key in keys:  # alternated, one run at a time on both sides
            start = time.perf_counter()
            shipped.append(simulate(setup, [key]))
            wall_native.append(time.perf_counter() - start)
            start = time.perf_counter()
            cosims.append(cosimulate_one(setup, key, Path(tmp)))
            wall_sumo.append(time.perf_counter() - start)
    cosim = joined(cosims)
    dev = deviations(cosim, simulate(setup, keys, plant=sumo_update(setup)))
    zoh = stack(shipped)
    m = dev["manoeuvres"][0]
    return {"builtin": name, "runs": runs, "steps": setup.n_steps, "vehicles": setup.n,
            "position_max": dev["position_max"], "speed_max": dev["speed_max"],
            "position_vs_shipped": float(np.abs(cosim.result.states[..., POS] - zoh.states[..., POS]).max()),
            "lateral_max": dev["lateral_max"], "lateral_bound": dev["lateral_bound"],
            "lane_mismatches": dev["lane_mismatches"], "decisions_agree": dev["decisions_agree"],
            "completed_sumo": m["completed_sumo"], "completed_native": m["completed_native"],
            "duration_max_difference": m["duration_max_difference"],
            "sumo_collision_runs": dev["sumo_collision_runs"],
            "wall_native_s": float(np.median(wall_native)), "wall_sumo_s": float(np.median(wall_sumo))}


def where(name: str) -> None:
    from platoonlab.manoeuvres import sumo

    setup, spent = builtin(name), [0.0, 0]
    advance = sumo.SumoLanes.advance

    def timed(self, *args):
        start = time.perf_counter()
        out = advance(self, *args)
        spent[0] += time.perf_counter() - start
        spent[1] += 1
        return out

    sumo.SumoLanes.advance = timed
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-") as tmp:
        start = time.perf_counter()
        cosimulate_one(setup, run_keys(SEED, 1)[0], Path(tmp))
        whole = time.perf_counter() - start
    print(f"{name}: {spent[1]} steps, {setup.n} vehicles: {whole:.2f} s, of which in SUMO {spent[0]:.2f} s "
          f"({1e3 * spent[0] / spent[1]:.2f} ms a step), the rest {1e3 * (whole - spent[0]) / spent[1]:.2f} ms a step")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--only", nargs="*", default=None)
    parser.add_argument("--where", default=None, help="time SUMO's share of one run of this built-in")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "manoeuvre_sumo.json")
    args = parser.parse_args()
    simulate(builtin("split", ["simulation.duration=1"]), run_keys(SEED, 1))  # compile the laws' kernels first
    if args.where:
        return where(args.where)
    rows = []
    print("| built-in | runs | max \\|dr\\| [m] vs loop on SUMO's update | max \\|dv\\| [m/s] | max \\|dr\\| [m] vs shipped loop "
          "| lateral max [m] (eq. 5) | lane mismatches | completed SUMO / native | duration diff. [s] "
          "| SUMO collision runs | one run [s]: loop / SUMO (ratio) |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---|")
    for name in args.only or NAMES:
        r = one(name, args.runs)
        rows.append(r)
        dd = "-" if r["duration_max_difference"] is None else f"{r['duration_max_difference']:.2f}"
        print(f"| {name} | {r['runs']} | {r['position_max']:.1e} | {r['speed_max']:.1e} | {r['position_vs_shipped']:.3f} "
              f"| {r['lateral_max']:.3f} ({r['lateral_bound']:.3f}) | {r['lane_mismatches']} "
              f"| {r['completed_sumo']} / {r['completed_native']} | {dd} | {r['sumo_collision_runs']} "
              f"| {r['wall_native_s']:.2f} / {r['wall_sumo_s']:.2f} ({r['wall_sumo_s'] / r['wall_native_s']:.2f}x) |",
              flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
