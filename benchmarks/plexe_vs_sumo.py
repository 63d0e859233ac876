"""PLEXE CACC platoon: platoonlab native beside SUMO's CC model through libsumo, one run.

    python benchmarks/plexe_vs_sumo.py [--repeat 3] [--batch 1000]

The built-in cacc-sinusoid (100 s, dt = 0.01 s, SUMO-exact vehicle update, undelayed
data) with 8 and with 100 vehicles, every step recorded on both sides (SUMO: positions,
speeds and accelerations read through libsumo each step; its stepping loop is timed,
not the network building or start-up), and platoonlab's batch of 1000 runs recorded
every 0.1 s. The two engines compute the same trajectories (tests/crosscheck).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import platoonlab  # noqa: E402
from platoonlab.adapters.sumo.plexe_run import run_plexe_in_sumo  # noqa: E402
from platoonlab.run.runner import execute  # noqa: E402
from platoonlab.scenario.load import load  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "plexe_vs_sumo.json")
    args = parser.parse_args()
    rows = []
    for n in (8, 100):
        loaded = load("cacc-sinusoid", [f"platoon.followers={n - 1}"])
        execute(loaded)  # warm-up
        ours = [execute(loaded) for _ in range(args.repeat)]
        t_ours = statistics.median(o.elapsed for o in ours)
        sumo = [run_plexe_in_sumo(ours[0].model) for _ in range(args.repeat)]
        t_sumo = statistics.median(s.stepping_seconds for s in sumo)
        deviation = float(np.abs(ours[0].result.position[:, 0] - sumo[0].position).max())
        steps = ours[0].model.grid.n_steps
        rows.append({"case": f"{n} vehicles, one run", "vehicles": n, "runs": 1, "platoonlab_s": t_ours,
                     "sumo_s": t_sumo, "speedup": t_sumo / t_ours, "max_position_deviation_m": deviation,
                     "platoonlab_vehicle_steps_per_s": n * steps / t_ours, "sumo_vehicle_steps_per_s": n * steps / t_sumo})
        if n == 8:
            batch = load("cacc-sinusoid", [f"runs={args.batch}", "simulation.record_period=0.1"])
            start = time.perf_counter()
            execute(batch)
            t_batch = time.perf_counter() - start
            rate = args.batch * n * steps / t_batch
            rows.append({"case": f"{n} vehicles, batch of {args.batch}", "vehicles": n, "runs": args.batch,
                         "platoonlab_s": t_batch, "platoonlab_vehicle_steps_per_s": rate,
                         "sumo_vehicle_steps_per_s": n * steps / t_sumo, "speedup": rate / (n * steps / t_sumo)})
    print(f"{'case':<28} {'platoonlab [s]':>14} {'SUMO [s]':>9} {'veh-steps/s ours':>17} {'SUMO':>9} {'ratio':>7}")
    for r in rows:
        print(f"{r['case']:<28} {r['platoonlab_s']:>14.3f} {r.get('sumo_s', float('nan')):>9.3f} "
              f"{r['platoonlab_vehicle_steps_per_s']:>17.3e} {r['sumo_vehicle_steps_per_s']:>9.2e} {r['speedup']:>7.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"platoonlab": platoonlab.__version__, "python": platform.python_version(),
                                    "numpy": np.__version__, "date": time.strftime("%Y-%m-%d"), "results": rows},
                                   indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
