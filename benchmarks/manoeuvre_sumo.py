"""The manoeuvre built-ins co-simulated with SUMO 1.28 (issue 28): deviations and run time.

    .venv/bin/python benchmarks/manoeuvre_sumo.py [--runs 2] [--only NAME ...]
    .venv/bin/python benchmarks/manoeuvre_sumo.py --where join-middle

Per built-in (nominal and 10 % loss), the same runs (same keys: the same beacon losses)
three ways: platoonlab's loop as shipped (the exact lag model, ZOH), the loop on SUMO's CC
vehicle update (``sumo_update``: the same command path, engine and Euler step as SUMO),
and co-simulated (platoonlab decides, SUMO moves the vehicles: manoeuvres/sumo.py).
Reported: the largest |position| and |speed| difference SUMO vs the loop on SUMO's update
(and vs the shipped loop), the largest lateral difference (eq. 5 bounds it by 0.14675 W
when both changes start at the same step), SUMO's lane index against the native lane,
completions and the largest duration difference, SUMO's own collision check; and the wall
time of one run in SUMO against one run of the shipped loop, alternated run by run in
this process (the ratio is what counts under load). ``--where NAME``: where one run's time
in SUMO goes (SUMO's start, its steps, the lane-change requests, the compiled tick), each
part timed in place.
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
from platoonlab.manoeuvres import sumo, tick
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


def where(name: str) -> dict:
    """Seconds spent in each part of one co-simulated run (run 0 of SEED), timed in place."""
    spent = {"start": 0.0, "sumo_steps": 0.0, "lane_requests": 0.0, "tick": 0.0}
    parts = {"start": (sumo.SumoLanes, "__init__"), "sumo_steps": (sumo.SumoLanes, "step"),
             "lane_requests": (sumo.SumoLanes, "steer"), "tick": (tick, "advance")}
    originals = {key: getattr(owner, attr) for key, (owner, attr) in parts.items()}

    def timed(key, f):
        def call(*args):
            start = time.perf_counter()
            out = f(*args)
            spent[key] += time.perf_counter() - start
            return out
        return call

    setup = builtin(name)
    for key, (owner, attr) in parts.items():
        setattr(owner, attr, timed(key, originals[key]))
    try:
        with tempfile.TemporaryDirectory(prefix="platoonlab-bench-") as tmp:
            start = time.perf_counter()
            cosimulate_one(setup, run_keys(SEED, 1)[0], Path(tmp))
            total = time.perf_counter() - start
    finally:
        for key, (owner, attr) in parts.items():
            setattr(owner, attr, originals[key])
    return {"builtin": name, "steps": setup.n_steps, "vehicles": setup.n, "total_s": total, **spent}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--only", nargs="*", default=None)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "manoeuvre_sumo.json")
    parser.add_argument("--where", metavar="NAME", default=None)
    args = parser.parse_args()
    warm = builtin("split", ["simulation.duration=1"])  # the tick's two specializations compiled first
    simulate(warm, run_keys(SEED, 1))
    simulate(warm, run_keys(SEED, 1), plant=sumo_update(warm))
    if args.where:
        r = where(args.where)
        print(f"{r['builtin']}: one run in SUMO {r['total_s']:.2f} s, {r['steps']} steps, {r['vehicles']} vehicles: "
              f"start {r['start']:.2f} s, " + ", ".join(f"{k} {r[k]:.2f} s ({r[k] / r['steps'] * 1e6:.0f} us a step)"
                                                        for k in ("sumo_steps", "tick", "lane_requests")))
        return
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
