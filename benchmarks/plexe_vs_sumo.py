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

from engines import (Rows, alternated, engine_cases, environment, median_reported, one_core, print_table,  # noqa: E402
                     simulation)

SCENARIO = "cacc-sinusoid"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--big", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "plexe_vs_sumo.json")
    args = parser.parse_args()
    rows = Rows()
    compiled, model = simulation(SCENARIO, [], "compiled")
    sumo_rate = deviation = t_compiled = None
    try:
        from platoonlab.adapters.sumo.plexe_run import run_plexe_in_sumo

        with one_core():
            t_sumo, t_compiled = alternated(lambda: run_plexe_in_sumo(model, record=False).stepping_seconds, compiled,
                                            args.repeat)
            with tempfile.TemporaryDirectory() as tmp:
                t_sumo_e2e, = median_reported(lambda: run_plexe_in_sumo(model, record=False, fcd=Path(tmp) / "fcd.xml"),
                                              args.repeat, "whole_seconds")
        sumo_rate = rows.reference("SUMO 1.28 via libsumo, CC model: simulation alone (reference)", t_sumo, model)
        rows.add("SUMO 1.28 end to end (start-up, FCD output every step)", t_sumo_e2e, model, reference=sumo_rate)
        deviation = float(np.abs(compiled().position[:, 0] - run_plexe_in_sumo(model).position).max())
    except ImportError as exc:
        print(f"SUMO reference skipped: {exc}")

    engine_cases(rows, SCENARIO, model, args.repeat, args.batch, args.big, sumo_rate, t_compiled)

    print_table(rows.rows)
    if deviation is not None:
        print(f"largest |compiled - SUMO| position: {deviation:.2e} m")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({**environment(), "scenario": SCENARIO, "steps": model.grid.n_steps,
                                    "max_position_deviation_vs_sumo_m": deviation, "results": rows.rows}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
