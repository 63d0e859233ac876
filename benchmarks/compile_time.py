"""What the compiled tick costs before it runs: the first compilation and the cached load.

    python benchmarks/compile_time.py [--out benchmarks/results/compile_time.json]

Each measurement is a fresh Python process with its own empty Numba cache directory
(NUMBA_CACHE_DIR), so the project's own cache is neither used nor disturbed:

- first process: ``import numba``, then the first simulate() of each scenario (which
  compiles the kernels that scenario needs; one specialization per controller family and
  network mode) minus the same simulate() run again;
- second process on the same cache: the same first simulate() (machine code loaded from
  the cache instead of compiled).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from engines import environment

# One scenario per kernel specialization (controller family x network mode).
SCENARIOS = ["lpf-trapezoid", "lpf-trapezoid-prescribed", "cacc-sinusoid", "cacc-sinusoid-lossy",
             "resilient-nominal-lpf"]

PROBE = r"""
import json, sys, time
t0 = time.perf_counter()
import numba
t_numba = time.perf_counter() - t0
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
out = {"import_numba_s": t_numba, "first_call_s": {}, "warm_call_s": {}}
for name in sys.argv[1:]:
    model = build_model(load(name))
    keys = run_keys(0, 1)
    t = time.perf_counter(); assert simulate(model, keys).engine == "compiled"; out["first_call_s"][name] = time.perf_counter() - t
    t = time.perf_counter(); simulate(model, keys); out["warm_call_s"][name] = time.perf_counter() - t
print(json.dumps(out))
"""


def probe(cache: Path, names: list[str]) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    done = subprocess.run([sys.executable, "-c", PROBE, *names], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "compile_time.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        first = probe(Path(tmp), SCENARIOS)
        cached = probe(Path(tmp), SCENARIOS)
    rows = []
    print(f"import numba: {first['import_numba_s']:.2f} s (first process), {cached['import_numba_s']:.2f} s (second)")
    print(f"{'scenario':<28} {'compile [s]':>12} {'cached load [s]':>16} {'run [s]':>9}")
    for name in SCENARIOS:
        compile_s = first["first_call_s"][name] - first["warm_call_s"][name]
        load_s = cached["first_call_s"][name] - cached["warm_call_s"][name]
        rows.append({"scenario": name, "compile_s": compile_s, "cached_load_s": load_s,
                     "warm_call_s": cached["warm_call_s"][name]})
        print(f"{name:<28} {compile_s:>12.2f} {load_s:>16.3f} {cached['warm_call_s'][name]:>9.4f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({**environment(), "import_numba_s": [first["import_numba_s"], cached["import_numba_s"]],
                                    "results": rows}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
