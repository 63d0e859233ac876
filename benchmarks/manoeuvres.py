"""Manoeuvre figures (issue 28): every manoeuvre built-in over many seeds, and the loop's speed.

    .venv/bin/python benchmarks/manoeuvres.py [--runs 100] [--repeat 3] [--only NAME ...]

Part 1: per built-in (nominal and 10 % loss), how many runs complete the manoeuvre,
abort, collide; the smallest gap; the duration; the manoeuvre messages sent; the peak
deceleration and jerk of the manoeuvring vehicle; the others' largest spacing error.

Part 1b (``--attacks``): every attack built-in (forged manoeuvre messages), with the
protocol's checks (and the detector of forged messages) on and off: runs in which a forged
message was refused, detected, either; the first detection; alarms and false alarms; the
identities isolated; the manoeuvre's outcome, collision runs, the smallest gap; and
attack-request-after-split with and without the old leader's accusation (its first
attack): the runs in which the split-off leader took the forger's request. Part 1 counts
the detector's alarms in the honest built-ins too (every one a false alarm).

Part 2: speed of the manoeuvre loop, its compiled tick (join-back-lossy: 5 vehicles, a
join during the run) against references in the same process: the same loop without the
manoeuvre, and the same 5 vehicles as one fixed L-P-F CACC platoon on both fixed engines
(numpy reference and compiled), same beacons, loss and duration, and on the compiled
engine with every link's beacons delivered, as the manoeuvre loop's full graph has them
(how much of the ratio is the graph); the compiled ones on
every core this process may use and on one thread (PLATOONLAB_THREADS=1). Median wall
time of ``--repeat`` alternated rounds after a warm-up round; the ratio is each case's
time over the fixed platoon's on the compiled engine with the same threads (issue 28's
target: at most 1.5).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from platoonlab.core.rng import run_keys
from platoonlab.engine import simulate as simulate_fixed
from platoonlab.manoeuvres import ATTACK_NAMES, NAMES, builtin, simulate
from platoonlab.manoeuvres.setup import Defenses
from platoonlab.manoeuvres.fixed import fixed_model
from platoonlab.manoeuvres.kind import detection_summary
from platoonlab.manoeuvres.metrics import manoeuvre_metrics


def outcomes(runs: int, names=NAMES) -> list[dict]:
    rows = []
    print("| built-in | runs | completed | aborted | collision runs | min gap [m] | duration [s] median (min-max) "
          "| messages median | peak decel [m/s^2] | peak jerk [m/s^3] | others' spacing error [m] | settle [s] median (max) "
          "| detector's alarms | wall [s] |")
    print("|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---|---:|---:|")
    for name in names:
        start = time.perf_counter()
        result = simulate(builtin(name), run_keys(2028, runs))
        wall = time.perf_counter() - start
        (m,) = manoeuvre_metrics(result)
        d = m["duration"][m["success"]]
        row = {"builtin": name, "runs": runs, "completed": int(m["success"].sum()),
               "aborted": int((result.aborted[:, 0] >= 0).sum()), "collision_runs": int((m["collisions"] > 0).sum()),
               "min_gap": float(m["min_gap"].min()),
               "duration": [float(np.median(d)), float(d.min()), float(d.max())] if d.size else None,
               "messages_median": float(np.median(m["messages"])), "peak_decel": float(m["peak_decel"].max()),
               "peak_jerk": float(m["peak_jerk"].max()), "others_spacing_error": float(m["others_spacing_error"].max()),
               "settled_runs": int(np.sum(~np.isnan(m["settle_time"]))),
               "settle_time": [float(np.nanmedian(m["settle_time"])), float(np.nanmax(m["settle_time"]))]
               if np.any(~np.isnan(m["settle_time"])) else None,
               "alarms": int(result.alarms.sum()), "wall_s": wall}
        rows.append(row)
        dur = "-" if row["duration"] is None else "{:.2f} ({:.2f}-{:.2f})".format(*row["duration"])
        settle = "-" if row["settle_time"] is None else "{:.1f} ({:.1f})".format(*row["settle_time"])
        if row["settle_time"] is not None and row["settled_runs"] < runs:
            settle += f", {runs - row['settled_runs']} unsettled"
        print(f"| {name} | {runs} | {row['completed']} | {row['aborted']} | {row['collision_runs']} | "
              f"{row['min_gap']:.2f} | {dur} | {row['messages_median']:.0f} | {row['peak_decel']:.2f} | "
              f"{row['peak_jerk']:.2f} | {row['others_spacing_error']:.3f} | {settle} | {row['alarms']} | {wall:.0f} |",
              flush=True)
    return rows


def attacks(runs: int) -> list[dict]:
    rows = []
    print("| built-in | checks | runs | forged refused (runs) | refused per run (mean) | detected (runs) "
          "| detected or refused (runs) | first detection, latest [s] | alarms per run (mean) | false alarms "
          "| isolated (identity: runs) | discarded per run (mean) | completed | aborted | collision runs | min gap [m] "
          "| wall [s] |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    for name in ATTACK_NAMES:
        for checks in (True, False):
            setup = dataclasses.replace(builtin(name), defenses=dataclasses.replace(builtin(name).defenses,
                                                                                     checks=checks))
            start = time.perf_counter()
            result = simulate(setup, run_keys(2028, runs))
            wall = time.perf_counter() - start
            refused = result.first_rejected >= 0
            row = {"builtin": name, "checks": checks, "runs": runs, "refused_runs": int(refused.sum()),
                   "refused_mean": float(result.rejected.mean()), **detection_summary(result),
                   "detected_or_refused_runs": int((refused | (result.first_detected >= 0)).sum()),
                   "completed": int((result.done[:, 0] >= 0).sum()),
                   "aborted": int((result.aborted[:, 0] >= 0).sum()),
                   "collision_runs": int((result.collisions > 0).sum()), "min_gap": float(result.min_gap.min()),
                   "wall_s": wall}
            rows.append(row)
            first = "-" if row["first_detected_max"] is None else f"{row['first_detected_max']:.2f}"
            isolated = ", ".join(f"{j}: {r}" for j, r in row["isolated_runs"].items()) or "-"
            print(f"| {name} | {'on' if checks else 'off'} | {runs} | {row['refused_runs']} | {row['refused_mean']:.1f} "
                  f"| {row['detected_runs']} | {row['detected_or_refused_runs']} | {first} | {row['alarms_mean']:.1f} "
                  f"| {row['false_alarms']} | {isolated} | {row['discarded_mean']:.1f} | {row['completed']} "
                  f"| {row['aborted']} | {row['collision_runs']} | {row['min_gap']:.2f} | {wall:.0f} |", flush=True)
    return rows


def inherited_accusation(runs: int) -> list[dict]:
    """attack-request-after-split: does the split-off leader (vehicle 3) take the forger's
    in-range request when it inherited its old leader's accusation, and when there was none?"""
    from platoonlab.manoeuvres.protocol import L_WAIT_POSITION

    setup = builtin("attack-request-after-split")
    leader, forger = setup.attacks[1].to, setup.attacks[1].sender
    rows = []
    print("\n| attack-request-after-split | runs | old leader's accusation | split-off leader isolates the forger (runs) "
          "| split-off leader took the forged request (runs) | discarded per run (mean) |")
    print("|---|---:|---|---:|---:|---:|")
    for label, attacks in (("both attacks", setup.attacks), ("only the requests to the split-off leader",
                                                             setup.attacks[1:])):
        result = simulate(dataclasses.replace(setup, attacks=attacks), run_keys(2028, runs))
        row = {"case": label, "runs": runs, "accused_by_old_leader": bool(len(attacks) > 1),
               "isolating_runs": int(result.isolated[:, leader, forger].sum()),
               "taken_runs": int((result.phase[:, :, leader] == L_WAIT_POSITION).any(axis=0).sum()),
               "discarded_mean": float(result.discarded.mean())}
        rows.append(row)
        print(f"| {label} | {runs} | {'yes' if row['accused_by_old_leader'] else 'none'} | {row['isolating_runs']} "
              f"| {row['taken_runs']} | {row['discarded_mean']:.1f} |", flush=True)
    return rows


def _alternated(cases: dict, repeat: int) -> dict[str, float]:
    """Median wall time of each case over ``repeat`` rounds, each round running every case
    once in turn (a busy machine's speed drifts from minute to minute: every case sees the
    same drift), after one warm-up round (compilation, caches)."""
    for work in cases.values():
        work()
    times = {name: [] for name in cases}
    for _ in range(repeat):
        for name, work in cases.items():
            start = time.perf_counter()
            work()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def _threads(count: int | None, work):
    """work run with PLATOONLAB_THREADS=count (None: as the environment has it)."""
    def run():
        before = os.environ.get("PLATOONLAB_THREADS")
        if count is not None:
            os.environ["PLATOONLAB_THREADS"] = str(count)
        try:
            work()
        finally:
            if before is None:
                os.environ.pop("PLATOONLAB_THREADS", None)
            else:
                os.environ["PLATOONLAB_THREADS"] = before
    return run


def speed(runs: int, repeat: int) -> dict:
    setup = builtin("join-back-lossy")
    keys = run_keys(2028, runs)
    still = dataclasses.replace(setup, manoeuvres=())
    compiled = fixed_model(setup, "compiled")
    full = fixed_model(setup, "compiled", graph="full")
    cases = {
        "manoeuvre loop, join during the run": (_threads(None, lambda: simulate(setup, keys)), "all"),
        "manoeuvre loop, no manoeuvre": (_threads(None, lambda: simulate(still, keys)), "all"),
        "fixed platoon, compiled engine": (_threads(None, lambda: simulate_fixed(compiled, keys)), "all"),
        "fixed platoon, compiled engine, every link's beacons (the loop's full graph)":
            (_threads(None, lambda: simulate_fixed(full, keys)), "all"),
        "manoeuvre loop, join during the run, 1 thread": (_threads(1, lambda: simulate(setup, keys)), "one"),
        "fixed platoon, compiled engine, 1 thread": (_threads(1, lambda: simulate_fixed(compiled, keys)), "one"),
        "fixed platoon, numpy engine": (lambda: simulate_fixed(fixed_model(setup, "numpy"), keys), "all"),
    }
    walls = _alternated({name: work for name, (work, _) in cases.items()}, repeat)
    reference = {"all": walls["fixed platoon, compiled engine"],
                 "one": walls["fixed platoon, compiled engine, 1 thread"]}
    print(f"\n{setup.n} vehicles, {runs} runs, {setup.n_steps} steps, {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.1f}, median of {repeat} alternated rounds:\n")
    print("| case | wall [s] | case / fixed platoon on the compiled engine, same threads |")
    print("|---|---:|---:|")
    ratios = {}
    for name, wall in walls.items():
        ratios[name] = wall / reference[cases[name][1]]
        print(f"| {name} | {wall:.3f} | {ratios[name]:.2f} |")
    return {"vehicles": setup.n, "runs": runs, "steps": setup.n_steps, "repeat": repeat, "wall_s": walls,
            "ratio_to_fixed_compiled": ratios}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--skip-outcomes", action="store_true")
    parser.add_argument("--attacks", action="store_true", help="part 1b only: the attack built-ins")
    parser.add_argument("--only", nargs="+", choices=NAMES, help="these built-ins' outcomes (the others' are kept)")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "manoeuvres.json")
    args = parser.parse_args()
    out = json.loads(args.out.read_text()) if args.out.is_file() else {}  # a skipped part keeps its last figures
    if args.attacks:
        out["attacks"] = attacks(args.runs)
        out["inherited_accusation"] = inherited_accusation(args.runs)
    elif not args.skip_outcomes:
        rows = outcomes(args.runs, args.only or NAMES)
        fresh = {row["builtin"] for row in rows}
        kept = [row for row in out.get("outcomes", []) if row["builtin"] not in fresh]
        out["outcomes"] = sorted(kept + rows, key=lambda row: NAMES.index(row["builtin"]))
    if not args.skip_speed and not args.attacks:
        out["speed"] = speed(args.runs, args.repeat)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
