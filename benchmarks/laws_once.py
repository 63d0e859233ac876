"""The numpy loop against the compiled tick, now that both run the same law kernels
(docs/engine.md, "The two engines, and the laws written once").

For each built-in: one run of its first 100 s on each engine, median of --repeat after a
warm-up (kernels loaded from the disk cache); the compiled tick is the reference in the
same run. Before the laws were written once, the numpy loop stepped numpy statements of
every law (issue 25's table: 180-310x the compiled tick); now it calls the laws' kernels
over its runs and keeps in numpy only the network, the radar and the recording.

    python benchmarks/laws_once.py [--repeat 5] [--out benchmarks/results/laws_once.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from engines import median_wall  # noqa: E402

from platoonlab.core.rng import run_keys  # noqa: E402
from platoonlab.engine import simulate  # noqa: E402
from platoonlab.scenario.build import build_model  # noqa: E402
from platoonlab.scenario.load import load  # noqa: E402

CASES = ("lpf-trapezoid", "cacc-sinusoid", "ploeg-sinusoid", "resilient-nominal-lpf",
         "resilient-manoeuvre-nominal-lpf", "resilient-sinusoid-braking-lpf-envelope")


def case(name: str, repeat: int) -> dict:
    out = {}
    for engine in ("compiled", "numpy"):
        loaded = load(name, ["runs=1", "simulation.duration=100", f"simulation.engine={engine}"])
        model = build_model(loaded)
        keys = run_keys(loaded.scenario.seed, 1)
        assert simulate(model, keys).engine == engine
        out[engine] = median_wall(lambda: simulate(model, keys), repeat)
    out["ratio"] = out["numpy"] / out["compiled"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    rows = {}
    for name in CASES:
        rows[name] = case(name, args.repeat)
        r = rows[name]
        print(f"{name:42s} compiled {r['compiled'] * 1e3:8.1f} ms   numpy {r['numpy'] * 1e3:8.1f} ms   "
              f"{r['ratio']:6.1f}x", flush=True)
    if args.out:
        args.out.write_text(json.dumps({"load": os.getloadavg(), "cases": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
