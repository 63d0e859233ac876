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

from engines import (Rows, alternated, engine_cases, environment, median_reported, one_core, print_table,  # noqa: E402
                     simulation)

SCENARIO = "lpf-trapezoid"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--big", type=int, default=1000, help="vehicles of the one large run")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "throughput.json")
    args = parser.parse_args()
    rows = Rows()
    compiled, model = simulation(SCENARIO, [], "compiled")
    sumo_rate = t_compiled = None
    try:
        from sumo_reference import run_sumo

        n, dt, duration = model.vehicles.n, model.grid.dt, model.grid.n_steps * model.grid.dt
        with one_core():
            t_sumo, t_compiled = alternated(lambda: run_sumo(n, duration, dt, 0, model.leader_speed).stepping,
                                            compiled, args.repeat)
            with tempfile.TemporaryDirectory() as tmp:
                t_sumo_e2e, = median_reported(
                    lambda: run_sumo(n, duration, dt, 0, model.leader_speed, Path(tmp) / "fcd.xml"), args.repeat, "whole")
        sumo_rate = rows.reference("SUMO 1.28 via libsumo, CC model: simulation alone (reference)", t_sumo, model)
        rows.add("SUMO 1.28 end to end (start-up, FCD output every step)", t_sumo_e2e, model, reference=sumo_rate)
    except ImportError as exc:
        print(f"SUMO reference skipped: {exc}")

    engine_cases(rows, SCENARIO, model, args.repeat, args.batch, args.big, sumo_rate, t_compiled)

    print_table(rows.rows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({**environment(), "scenario": SCENARIO, "steps": model.grid.n_steps,
                                    "results": rows.rows}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
