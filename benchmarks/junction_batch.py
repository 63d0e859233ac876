"""The junction built-ins one run per crossing call against all their runs in one call.

    .venv/bin/python benchmarks/junction_batch.py [--rounds 3] [NAME ...]

For each built-in (default: junction-stale-guard, junction-random, junction-stale): the
wall time of ``execute_junction`` with ``batch=1`` (one ``simulate_crossings`` call per run,
the per-step overhead paid once per run, as before the batching) and with the default
batch (every run together), alternated in one process, median of the rounds; both give
the same numbers (checked here on the metrics). Then what splitting a batch back into
per-run results costs (their own copies of the records).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from platoonlab.core.rng import RunKey
from platoonlab.junction import crossing
from platoonlab.junction.build import detection_of, gains_of, guard_of, junction_of, network_of, vehicles_of
from platoonlab.junction.run import execute_junction, steps_per_record
from platoonlab.scenario.load import load

NAMES = ("junction-stale-guard", "junction-random", "junction-stale")


def timed(loaded, batch: int | None):
    start = time.perf_counter()
    out = execute_junction(loaded, batch=batch)
    return time.perf_counter() - start, out.metrics


def split_cost(loaded) -> tuple[float, float]:
    """(seconds to simulate every run of the coordinated crossing in one batch, seconds to split it
    into per-run results); without the attacks, which do not change what is split."""
    sc = loaded.scenario
    junction = junction_of(sc)
    keys = [RunKey(sc.seed, b) for b in range(sc.runs)]
    fleets = [vehicles_of(sc, junction, key) for key in keys]
    net = network_of(sc, len(fleets[0]), loaded.base_dir)
    start = time.perf_counter()
    batch = crossing._simulate(junction, fleets, gains_of(sc), sc.simulation.dt, sc.simulation.duration, net, keys,
                               True, steps_per_record(sc), [], detection_of(sc), guard_of(sc))
    simulated = time.perf_counter() - start
    start = time.perf_counter()
    [batch.result(fleet, None, b) for b, fleet in enumerate(fleets)]
    return simulated, time.perf_counter() - start


def measure(name: str, rounds: int) -> dict:
    """One built-in's wall times, one run per call and every run in one, alternated."""
    loaded = load(name)
    execute_junction(loaded, runs=range(1))  # compile the kernels outside the timings
    single, batched = [], []
    for _ in range(rounds):
        wall, one_by_one = timed(loaded, 1)
        single.append(wall)
        wall, together = timed(loaded, None)
        batched.append(wall)
        assert json.dumps(one_by_one, default=repr) == json.dumps(together, default=repr), name
    return {"name": name, "runs": loaded.scenario.runs, "single_s": statistics.median(single),
            "batched_s": statistics.median(batched), "single_rounds": single, "batched_rounds": batched,
            "split_s": split_cost(loaded)[1]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=list(NAMES))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "junction_batch.json")
    args = parser.parse_args()
    print("| built-in | runs | one run per call [s] | all runs in one call [s] | speed-up | split [ms] |")
    print("|---|---:|---:|---:|---:|---:|")
    rows = [measure(name, args.rounds) for name in args.names]
    for r in rows:
        print(f"| {r['name']} | {r['runs']} | {r['single_s']:.2f} | {r['batched_s']:.2f} | "
              f"{r['single_s'] / r['batched_s']:.1f}x | {1e3 * r['split_s']:.1f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
