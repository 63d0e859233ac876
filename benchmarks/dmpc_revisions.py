"""The DMPC's run time against an earlier revision of the code (issue 25: "DMPC paper example
at least 2x faster").

    python benchmarks/dmpc_revisions.py [--against REV] [--rounds 5] [--repeat 7]
                                        [--out benchmarks/results/dmpc_revisions.json]

Two cases of Yan et al. 2020 Section 5.1 (built-in ``dmpc-paper``: 6 vehicles, 5 followers,
T = 0.1 s, N = 20): the delay-free example (every period an optimization instant, 20 s) and
``dmpc-paper`` itself (delay sequence (34): 15 rounds in 200 steps). Each measurement is a
fresh process of one revision that builds and simulates the case ``--repeat`` times after a
warm-up (kernels from the cache) and reports the CPU time of each simulation (the process's
own, less inflated than the wall clock when other jobs share the cores). The processes of
this checkout and of a git worktree of ``--against`` alternate, ``--rounds`` times per case:
the reference is in the same run. Reported: the medians over rounds of each process's
minimum and median, and their ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The commit before the DMPC's trajectories were compiled (9af42f0): the DMPC of the issue.
DEFAULT_AGAINST = "9af42f0^"
CASES = {"delay-free 20 s": ['network.delay={ type = "constant", value = 0.0 }', "simulation.duration=20"],
         "dmpc-paper": []}

CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
from platoonlab.core.rng import run_keys
from platoonlab.engine import simulate
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
overrides, repeat = json.loads(sys.argv[1]), int(sys.argv[2])
def one():
    model = build_model(load("dmpc-paper", overrides))
    start = time.process_time()
    simulate(model, run_keys(0, 1))
    return time.process_time() - start
one()
print(json.dumps([one() for _ in range(repeat)]))
"""


def measure(source: Path, overrides: list[str], repeat: int) -> list[float]:
    env = {**os.environ, "PYTHONPATH": str(source / "src"), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(overrides), str(repeat)], capture_output=True,
                          text=True, env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default=DEFAULT_AGAINST)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/dmpc_revisions.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        reference = Path(folder) / "against"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(reference), args.against],
                       check=True, capture_output=True)
        try:
            results = {}
            for case, overrides in CASES.items():
                rows = {"against": [], "this": []}
                for _ in range(args.rounds):
                    for name, source in (("against", reference), ("this", ROOT)):
                        times = measure(source, overrides, args.repeat)
                        rows[name].append({"min": min(times), "median": statistics.median(times)})
                summary = {name: {stat: statistics.median(r[stat] for r in rs) for stat in ("min", "median")}
                           for name, rs in rows.items()}
                ratio = {stat: summary["against"][stat] / summary["this"][stat] for stat in ("min", "median")}
                results[case] = {"rounds": rows, "summary": summary, "speedup": ratio}
                print(f"{case}: against {summary['against']['min'] * 1e3:.1f} ms, this "
                      f"{summary['this']['min'] * 1e3:.1f} ms (minima): {ratio['min']:.2f}x "
                      f"(medians {ratio['median']:.2f}x)")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(reference)],
                           capture_output=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"against": args.against, "rounds": args.rounds, "repeat": args.repeat,
                                    "load_average": os.getloadavg(), "host": platform.node(),
                                    "cases": results}, indent=1))


if __name__ == "__main__":
    main()
