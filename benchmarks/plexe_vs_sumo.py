"""PLEXE CACC platoon: the compiled tick and the numpy loop beside SUMO's CC model.

    python benchmarks/plexe_vs_sumo.py [--repeat 5] [--batch 1000] [--big 1000]

The built-in cacc-sinusoid (PLEXE's sinusoidal leader, CACC with SUMO's defaults, SUMO's
vehicle update, undelayed data, 100 s at dt = 0.01 s), whose trajectories equal SUMO's to
~1e-11 m (tests/crosscheck), measured in one process:

- one 8-vehicle run, every step recorded: compiled and numpy engines (simulation alone,
  and end to end with the run folder written) beside SUMO 1.28 through libsumo running the
  same platoon (simulation alone: nothing read back; end to end: FCD output written);
- a batch of ``--batch`` runs recorded every 0.1 s (every core);
- one run of ``--big`` vehicles recorded every 0.1 s.

Ratios are to SUMO's vehicle-steps per second in the same process. Median of repeats.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from engines import (end_to_end, environment, median_reported, median_wall, print_table,  # noqa: E402
                     simulation, vehicle_steps)

SCENARIO = "cacc-sinusoid"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--big", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "plexe_vs_sumo.json")
    args = parser.parse_args()
    rows = []

    def row(case, wall, model, runs=1, reference=None):
        rate = runs * vehicle_steps(model) / wall
        rows.append({"case": case, "wall_s": wall, "runs": runs, "vehicles": model.vehicles.n,
                     "vehicle_steps_per_s": rate, "speedup_vs_reference": None if reference is None else rate / reference})
        return rate

    compiled, model = simulation(SCENARIO, [], "compiled")
    numpy_run, _ = simulation(SCENARIO, [], "numpy")

    sumo_rate = deviation = None
    try:
        from platoonlab.adapters.sumo.plexe_run import run_plexe_in_sumo

        t_sumo, = median_reported(lambda: run_plexe_in_sumo(model, record=False), args.repeat, "stepping_seconds")
        with tempfile.TemporaryDirectory() as tmp:
            t_sumo_e2e, = median_reported(lambda: run_plexe_in_sumo(model, record=False, fcd=Path(tmp) / "fcd.xml"),
                                          args.repeat, "whole_seconds")
        sumo_rate = row("SUMO 1.28 via libsumo, CC model: simulation alone (reference)", t_sumo, model)
        rows[-1]["speedup_vs_reference"] = 1.0
        row("SUMO 1.28 end to end (start-up, FCD output every step)", t_sumo_e2e, model, reference=sumo_rate)
        deviation = float(np.abs(compiled().position[:, 0] - run_plexe_in_sumo(model).position).max())
    except ImportError as exc:
        print(f"SUMO reference skipped: {exc}")

    row("compiled, one run, every step recorded: simulation alone", median_wall(compiled, args.repeat), model,
        reference=sumo_rate)
    row("numpy, one run, every step recorded: simulation alone", median_wall(numpy_run, args.repeat), model,
        reference=sumo_rate)
    row("compiled, one run: end to end (build, simulate, run folder)",
        median_wall(end_to_end(SCENARIO, [], "compiled"), args.repeat), model, reference=sumo_rate)
    row("numpy, one run: end to end (build, simulate, run folder)",
        median_wall(end_to_end(SCENARIO, [], "numpy"), args.repeat), model, reference=sumo_rate)

    batch, batch_model = simulation(SCENARIO, [f"runs={args.batch}", "simulation.record_period=0.1"], "compiled")
    row(f"compiled, batch of {args.batch} runs recorded every 0.1 s (all cores)",
        median_wall(batch, max(1, args.repeat // 2)), batch_model, runs=args.batch, reference=sumo_rate)
    small = max(1, args.batch // 10)
    numpy_batch, _ = simulation(SCENARIO, [f"runs={small}", "simulation.record_period=0.1"], "numpy")
    row(f"numpy, batch of {small} runs recorded every 0.1 s", median_wall(numpy_batch, 1), batch_model, runs=small,
        reference=sumo_rate)

    big_over = [f"platoon.followers={args.big - 1}", "simulation.record_period=0.1"]
    big, big_model = simulation(SCENARIO, big_over, "compiled")
    row(f"compiled, one run of {args.big} vehicles recorded every 0.1 s", median_wall(big, max(1, args.repeat // 2)),
        big_model, reference=sumo_rate)
    numpy_big, _ = simulation(SCENARIO, big_over, "numpy")
    row(f"numpy, one run of {args.big} vehicles recorded every 0.1 s", median_wall(numpy_big, 1), big_model,
        reference=sumo_rate)

    print_table(rows)
    if deviation is not None:
        print(f"largest |compiled - SUMO| position: {deviation:.2e} m")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({**environment(), "scenario": SCENARIO, "steps": model.grid.n_steps,
                                    "max_position_deviation_vs_sumo_m": deviation, "results": rows}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
