"""Instructions per run of a simulation under callgrind, against another revision.

    python benchmarks/instructions.py [--against REV] [--scenario lpf-trapezoid] [--set KEY=VALUE ...]
                                      [--runs 5] [--out benchmarks/results/instructions.json]

The wall clock of this shared machine changes by 2x from one minute to the next; the
number of instructions a run executes does not. The compiled tick's time follows it (one
round took a third of its instructions away and 25-31 % of its time: README.md), so
changes to the tick are measured here first.

Each measurement is a fresh process under ``valgrind --tool=callgrind --instr-atstart=no``:
the scenario is built and simulated twice outside the count (kernels loaded or compiled),
then simulated ``--runs`` times between CALLGRIND_START_INSTRUMENTATION and
CALLGRIND_STOP_INSTRUMENTATION (a two-function C shim, built here with the C compiler
against valgrind's header). Reported per run: every instruction, those of compiled code
(the Numba kernels: code without a file, callgrind's ``???`` object) and the rest (Python,
numpy, libc). ``--against REV`` measures a git worktree of REV the same way, in the same
run: the reference of the ratio.

valgrind emulates no AVX-512: Numba compiles for the CPU valgrind reports (the first
measurement of each revision compiles, into its own cache), so the vector code differs
from the native one; the counts compare revisions, not the native instruction stream.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from engines import environment

ROOT = Path(__file__).resolve().parents[1]

SHIM = r"""
#include <valgrind/callgrind.h>
void count_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; }
void count_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS; }
"""

PROBE = r"""
import ctypes, sys
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
shim, runs, name = ctypes.CDLL(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
loaded = load(name, sys.argv[4:] + ["simulation.engine=compiled"])
model, keys = build_model(loaded), run_keys(loaded.scenario.seed, loaded.scenario.runs)
for _ in range(2):
    assert simulate(model, keys).engine == "compiled"
shim.count_start()
for _ in range(runs):
    simulate(model, keys)
shim.count_stop()
"""


def build_shim(folder: Path) -> Path:
    source, library = folder / "count.c", folder / "libcount.so"
    source.write_text(SHIM)
    compiler = os.environ.get("CC", "cc")
    subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    return library


def self_costs(profile: Path) -> dict[str, int]:
    """Instructions per object (shared library, or ``???`` for code without one) in a
    callgrind profile (format: valgrind's callgrind/docs, "Callgrind Format Specification")."""
    names: dict[str, str] = {}
    costs: dict[str, int] = {}
    current, skip_next = "", False
    for line in profile.read_text().splitlines():
        if line.startswith(("ob=", "cob=")):
            ident, _, name = line.split("=", 1)[1].partition(" ")
            if name:
                names[ident] = name
            if line.startswith("ob="):
                current = names.get(ident, ident)
            continue
        if line.startswith("calls="):
            skip_next = True  # the next cost line is the call's inclusive cost
            continue
        if not line or not (line[0].isdigit() or line[0] in "+-*"):
            continue
        if skip_next:
            skip_next = False
            continue
        fields = line.split()
        if len(fields) >= 2:
            costs[current] = costs.get(current, 0) + int(fields[1])
    return costs


def measure(source: Path, library: Path, runs: int, scenario: str, overrides: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        env = {**os.environ, "PYTHONPATH": str(source / "src")}
        subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}",
                        sys.executable, "-c", PROBE, str(library), str(runs), scenario, *overrides],
                       env=env, check=True, capture_output=True, text=True)
        dumps = sorted(Path(tmp).glob("callgrind.out*"))
        costs: dict[str, int] = {}
        for dump in dumps:
            for name, n in self_costs(dump).items():
                costs[name] = costs.get(name, 0) + n
    total = sum(costs.values())
    compiled = costs.get("???", 0)
    return {"per_run": total / runs, "compiled_per_run": compiled / runs, "other_per_run": (total - compiled) / runs}


def worktree(rev: str, folder: Path) -> Path:
    path = folder / "against"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), rev], check=True,
                   capture_output=True)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", help="git revision to measure beside the checkout (the reference)")
    parser.add_argument("--scenario", default="lpf-trapezoid")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "instructions.json")
    args = parser.parse_args()
    for tool in ("valgrind", os.environ.get("CC", "cc")):
        if shutil.which(tool) is None:
            sys.exit(f"instructions.py: {tool} not found (apt-get install valgrind gcc)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        library = build_shim(folder)
        rows = []
        sources = [("checkout", ROOT)]
        if args.against:
            sources.insert(0, (args.against, worktree(args.against, folder)))
        try:
            for label, source in sources:
                row = {"revision": label, **measure(source, library, args.runs, args.scenario, args.set)}
                rows.append(row)
                print(f"{label:<12} {row['per_run']:>12.4g} instructions per run "
                      f"(compiled {row['compiled_per_run']:.4g}, other {row['other_per_run']:.4g})", flush=True)
        finally:
            if args.against:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder / "against")],
                               check=False, capture_output=True)
    if len(rows) == 2:
        print(f"checkout / {args.against}: {rows[1]['per_run'] / rows[0]['per_run']:.3f} (all), "
              f"{rows[1]['compiled_per_run'] / rows[0]['compiled_per_run']:.3f} (compiled)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({**environment(), "scenario": args.scenario, "overrides": args.set,
                                    "runs": args.runs, "results": rows}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
