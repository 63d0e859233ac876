"""Simulated vehicle-steps per wall second: the compiled tick, the numpy loop and SUMO.

    python benchmarks/throughput.py [--repeat 5] [--batch 1000] [--out benchmarks/results/throughput.json]

The built-in 8-vehicle L-P-F trapezoid (adaptive synchronization, 10 Hz staggered beacons
with uniform 10-50 ms latency, 100 s at dt = 0.01 s), measured in one process:

- one run, every step recorded: compiled and numpy engines (simulation alone, and end to
  end with the run folder written) beside SUMO 1.28 through libsumo (the same 8 vehicles,
  CC model, the leader's speed set every step; simulation alone: nothing read back; end to
  end: FCD output of every step written);
- a batch of ``--batch`` runs recorded every 0.1 s (every core);
- one run of 1000 vehicles recorded every 0.1 s.

Reference of each ratio: SUMO's vehicle-steps per second in the same process (per-core
engines on one run; the batch uses every core). Median of ``--repeat`` (fewer for the
long cases). No wall-clock assertion anywhere: the figures go to the JSON file.
"""

from __future__ import annotations

import os

# BLAS stays on one core: the numpy engine's small products must not spread over threads.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from engines import (end_to_end, environment, median_reported, median_wall, print_table,  # noqa: E402
                     simulation, vehicle_steps)

SCENARIO = "lpf-trapezoid"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--big", type=int, default=1000, help="vehicles of the one large run")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "throughput.json")
    args = parser.parse_args()
    rows = []

    def row(case, wall, model, runs=1, reference=None):
        rate = runs * vehicle_steps(model) / wall
        rows.append({"case": case, "wall_s": wall, "runs": runs, "vehicles": model.vehicles.n,
                     "vehicle_steps_per_s": rate, "speedup_vs_reference": None if reference is None else rate / reference})
        return rate

    compiled, model = simulation(SCENARIO, [], "compiled")
    numpy_run, _ = simulation(SCENARIO, [], "numpy")
    t_compiled = median_wall(compiled, args.repeat)
    t_numpy = median_wall(numpy_run, args.repeat)
    t_compiled_e2e = median_wall(end_to_end(SCENARIO, [], "compiled"), args.repeat)
    t_numpy_e2e = median_wall(end_to_end(SCENARIO, [], "numpy"), args.repeat)

    sumo_rate = None
    try:
        from sumo_reference import run_sumo

        n, dt, duration = model.vehicles.n, model.grid.dt, model.grid.n_steps * model.grid.dt
        t_sumo, = median_reported(lambda: run_sumo(n, duration, dt, 0, model.leader_speed), args.repeat, "stepping")
        with tempfile.TemporaryDirectory() as tmp:
            t_sumo_e2e, = median_reported(lambda: run_sumo(n, duration, dt, 0, model.leader_speed, Path(tmp) / "fcd.xml"),
                                          args.repeat, "whole")
        sumo_rate = row("SUMO 1.28 via libsumo, CC model: simulation alone (reference)", t_sumo, model)
        rows[-1]["speedup_vs_reference"] = 1.0
        row("SUMO 1.28 end to end (start-up, FCD output every step)", t_sumo_e2e, model, reference=sumo_rate)
    except ImportError as exc:
        print(f"SUMO reference skipped: {exc}")

    row("compiled, one run, every step recorded: simulation alone", t_compiled, model, reference=sumo_rate)
    row("numpy, one run, every step recorded: simulation alone", t_numpy, model, reference=sumo_rate)
    row("compiled, one run: end to end (build, simulate, run folder)", t_compiled_e2e, model, reference=sumo_rate)
    row("numpy, one run: end to end (build, simulate, run folder)", t_numpy_e2e, model, reference=sumo_rate)

    batch_over = [f"runs={args.batch}", "simulation.record_period=0.1"]
    batch, batch_model = simulation(SCENARIO, batch_over, "compiled")
    row(f"compiled, batch of {args.batch} runs recorded every 0.1 s (all cores)",
        median_wall(batch, max(1, args.repeat // 2)), batch_model, runs=args.batch, reference=sumo_rate)
    numpy_batch, _ = simulation(SCENARIO, [f"runs={max(1, args.batch // 10)}", "simulation.record_period=0.1"], "numpy")
    row(f"numpy, batch of {max(1, args.batch // 10)} runs recorded every 0.1 s", median_wall(numpy_batch, 1),
        batch_model, runs=max(1, args.batch // 10), reference=sumo_rate)

    big_over = [f"platoon.followers={args.big - 1}", "simulation.record_period=0.1"]
    big, big_model = simulation(SCENARIO, big_over, "compiled")
    row(f"compiled, one run of {args.big} vehicles recorded every 0.1 s", median_wall(big, max(1, args.repeat // 2)),
        big_model, reference=sumo_rate)
    numpy_big, _ = simulation(SCENARIO, big_over, "numpy")
    row(f"numpy, one run of {args.big} vehicles recorded every 0.1 s", median_wall(numpy_big, 1), big_model,
        reference=sumo_rate)

    print_table(rows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({**environment(), "scenario": SCENARIO, "steps": model.grid.n_steps,
                                    "results": rows}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
