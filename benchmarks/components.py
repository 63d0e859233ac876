"""Controller components against the built-in laws, in one process (docs/extending.md).

The same scenario (cacc-sinusoid: 8 vehicles, L-P-F beacons, 100 s at 0.01 s, one run,
every step recorded) with its controller replaced:

- built-in CACC (the reference, its own kernel);
- the same CACC written as a component (benchmarks/component_cacc.py): the slot's cost;
- the Intelligent Driver Model of examples/platoonlab-examples (installed: type = "idm"):
  an external law named by a scenario file, the issue-25 target (within 1.5x of CACC).

Each case is compiled first (untimed), then the cases alternate, REPEATS times each; the
figures are the medians and each one's ratio to the built-in CACC of the same rounds.
Usage: python benchmarks/components.py [--repeats 31] [--runs 1]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import platoonlab as pl  # noqa: E402
from engines import environment  # noqa: E402

CASES = {
    "builtin-cacc": [],
    "component-cacc": ['controller={type="python", entry="component_cacc:ComponentCacc"}'],
    "idm (examples package)": ['controller={type="idm"}'],
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=31)
    parser.add_argument("--runs", type=int, default=1)
    args = parser.parse_args()
    models = {name: pl.build_model(pl.load("cacc-sinusoid", [*extra, f"runs={args.runs}"]))
              for name, extra in CASES.items()}
    keys = pl.run_keys(1, args.runs)
    times = {name: [] for name in models}
    for name, model in models.items():  # compile (or load the cache), untimed
        assert pl.simulate(model, keys).engine == "compiled", name
    for _ in range(args.repeats):
        for name, model in models.items():
            start = time.perf_counter()
            pl.simulate(model, keys)
            times[name].append(time.perf_counter() - start)
    reference = statistics.median(times["builtin-cacc"])
    out = {"environment": environment(), "repeats": args.repeats, "runs": args.runs, "cases": {}}
    for name, values in times.items():
        median = statistics.median(values)
        out["cases"][name] = {"median_s": median, "min_s": min(values), "max_s": max(values),
                              "ratio_to_builtin_cacc": median / reference}
        print(f"{name:<24} median {median * 1e3:7.2f} ms  (min {min(values) * 1e3:.2f}, max {max(values) * 1e3:.2f})"
              f"  {median / reference:5.2f}x built-in CACC")
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    (results / "components.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
