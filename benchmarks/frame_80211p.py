"""The 802.11p frame level on the compiled tick against the analytical level (issue 25).

In one process, pinned to one core (engines.one_core), the median simulation time of one
run of each built-in, after a warm-up (kernels loaded from Numba's cache), the two
levels alternated so both medians come from the same minutes:

- cacc-sinusoid-80211p (analytical, the reference) and cacc-sinusoid-80211p-frame
  (frame level), 8 vehicles, 100 s: the issue's target, frame within 10x of analytical;
- cacc-sinusoid-80211p-50 and cacc-sinusoid-80211p-50-background, 50 vehicles (the
  second with two background stations), for the scale.

The frame level on the numpy engine (which calls the same compiled medium) is timed once
per pair for comparison. Writes benchmarks/results/frame_80211p.json.

    .venv/bin/python benchmarks/frame_80211p.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from engines import environment, one_core, simulation

PAIRS = (("cacc-sinusoid-80211p", "cacc-sinusoid-80211p-frame"),
         ("cacc-sinusoid-80211p-50", "cacc-sinusoid-80211p-50-background"))
OUT = Path(__file__).resolve().parent / "results" / "frame_80211p.json"


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def pair(reference: str, frame: str, repeat: int) -> dict:
    """Medians [s] of the two levels' simulations, alternated call by call."""
    analytical, _ = simulation(reference, ["runs=1"], "compiled")
    medium, _ = simulation(frame, ["runs=1"], "compiled")
    numpy_frame, _ = simulation(frame, ["runs=1"], "numpy")
    analytical(), medium()  # warm-up
    a, f = [], []
    for _ in range(repeat):
        a.append(timed(analytical))
        f.append(timed(medium))
    numpy_time = timed(numpy_frame)
    out = {"analytical": reference, "frame": frame, "analytical_s": statistics.median(a),
           "frame_s": statistics.median(f), "frame_numpy_engine_s": numpy_time,
           "analytical_all_s": a, "frame_all_s": f}
    out["ratio"] = out["frame_s"] / out["analytical_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    env = environment()
    with one_core():
        rows = [pair(a, f, args.repeat) for a, f in PAIRS]
    env["load_average_1min_after"] = environment()["load_average_1min"]
    for r in rows:
        print(f"{r['frame']}: compiled {1e3 * r['frame_s']:.1f} ms vs {r['analytical']} "
              f"{1e3 * r['analytical_s']:.2f} ms = {r['ratio']:.1f}x; "
              f"frame level on the numpy engine {r['frame_numpy_engine_s']:.2f} s")
    print(f"load average {env['load_average_1min']} -> {env['load_average_1min_after']}")
    OUT.write_text(json.dumps({"environment": env, "pairs": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
