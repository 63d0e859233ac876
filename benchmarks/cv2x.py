"""The LTE-V2X Mode 4 sidelink's cost (issue 30).

In one process pinned to one core (engines.one_core):

- the analytical level in the platoon loop: one run of cacc-sinusoid-lte-mode4 (8 vehicles, 100 s,
  compiled engine) against cacc-sinusoid-80211p (the same platoon over 802.11p's analytical level,
  the reference), alternated call by call after a warm-up, medians of ``--repeat``: the issue's
  target, within 3x;
- the one-off construction of the sidelink's tables (the model of network/cv2x/analytical.py on a
  2 m grid to 3 km), which a run pays once per parameter set (cached);
- the event level (network/cv2x/event.py) on the paper's highway: simulated seconds per wall second
  at 100 and 200 vehicles/km, 10 Hz, 2 runs.

Writes benchmarks/results/cv2x.json.

    .venv/bin/python benchmarks/cv2x.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from engines import environment, one_core, simulation

OUT = Path(__file__).resolve().parent / "results" / "cv2x.json"


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def platoon(repeat: int) -> dict:
    reference, _ = simulation("cacc-sinusoid-80211p", ["runs=1"], "compiled")
    sidelink, _ = simulation("cacc-sinusoid-lte-mode4", ["runs=1"], "compiled")
    reference(), sidelink()  # warm-up (kernels, the sidelink's tables)
    a, s = [], []
    for _ in range(repeat):
        a.append(timed(reference))
        s.append(timed(sidelink))
    out = {"reference": "cacc-sinusoid-80211p", "sidelink": "cacc-sinusoid-lte-mode4",
           "reference_s": statistics.median(a), "sidelink_s": statistics.median(s),
           "reference_all_s": a, "sidelink_all_s": s}
    out["ratio"] = out["sidelink_s"] / out["reference_s"]
    return out


def table_build() -> dict:
    from platoonlab.network.cv2x.analytical import tables
    from platoonlab.network.cv2x.params import SidelinkMode4

    walls = {}
    for density in (0.1, 0.2):
        tables.cache_clear()
        walls[f"{density * 1000:g} veh/km"] = timed(lambda: tables(SidelinkMode4(density=density)))
    return walls


def event_level() -> dict:
    from platoonlab.network.cv2x.event import highway_experiment
    from platoonlab.network.cv2x.params import SidelinkMode4

    out = {}
    for density in (0.1, 0.2):
        wall = timed(lambda: highway_experiment(SidelinkMode4(density=density), runs=2, duration=4.0, seed=1,
                                                warmup=1.0))
        out[f"{density * 1000:g} veh/km"] = {"vehicles_per_run": int(2000 * density), "runs": 2,
                                              "simulated_s": 5.0, "wall_s": wall,
                                              "simulated_s_per_wall_s": 5.0 / wall}
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    env = environment()
    with one_core():
        row = platoon(args.repeat)
        tables_s = table_build()
        event = event_level()
    env["load_average_1min_after"] = environment()["load_average_1min"]
    print(f"{row['sidelink']}: {1e3 * row['sidelink_s']:.2f} ms vs {row['reference']} "
          f"{1e3 * row['reference_s']:.2f} ms = {row['ratio']:.2f}x")
    print("sidelink tables: " + ", ".join(f"{k} {v:.2f} s" for k, v in tables_s.items()))
    print("event level: " + ", ".join(f"{k} {v['simulated_s_per_wall_s']:.2f} simulated s / s"
                                      for k, v in event.items()))
    print(f"load average {env['load_average_1min']} -> {env['load_average_1min_after']}")
    OUT.write_text(json.dumps({"environment": env, "platoon": row, "tables_s": tables_s, "event_level": event},
                              indent=1) + "\n")


if __name__ == "__main__":
    main()
