"""The C-V2X sidelink's event level on the compiled tick against its analytical level (issue 30).

In one process, pinned to one core (engines.one_core), the median simulation time of one run
(8 vehicles, 100 s, density 100 vehicles/km: 200 background stations) of each built-in at its
analytical level (the reference) and with ``network.channel.level=event``, the two alternated call by
call after a warm-up (kernels loaded from Numba's cache), so both medians come from the same minutes:

- cacc-sinusoid-lte-mode4 (LTE-V2X Mode 4, 1 ms subframes: 100 000 subframes);
- lpf-trapezoid-nr-mode2 (NR-V2X Mode 2 at 30 kHz: 200 000 slots of 0.5 ms).

The event level on the numpy engine (which calls the same compiled step, network/cv2x/platoon.py,
run by run) is timed once per pair. Writes benchmarks/results/cv2x_event.json.

    cd benchmarks && PYTHONPATH=../src:.. ../.venv/bin/python cv2x_event.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from engines import environment, one_core, simulation

CASES = ("cacc-sinusoid-lte-mode4", "lpf-trapezoid-nr-mode2")
OUT = Path(__file__).resolve().parent / "results" / "cv2x_event.json"
EVENT = ["network.channel.level=event"]


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def pair(name: str, repeat: int, duration: float | None) -> dict:
    """Medians [s] of the two levels' simulations, alternated call by call."""
    common = ["runs=1"] + ([] if duration is None else [f"simulation.duration={duration}"])
    analytical, model = simulation(name, common, "compiled")
    event, _ = simulation(name, common + EVENT, "compiled")
    numpy_event, _ = simulation(name, common + EVENT, "numpy")
    analytical(), event()  # warm-up
    a, e = [], []
    for _ in range(repeat):
        a.append(timed(analytical))
        e.append(timed(event))
    numpy_time = timed(numpy_event)
    out = {"scenario": name, "duration_s": model.grid.n_steps * model.grid.dt, "analytical_s": statistics.median(a),
           "event_s": statistics.median(e), "event_numpy_engine_s": numpy_time, "analytical_all_s": a,
           "event_all_s": e}
    out["ratio"] = out["event_s"] / out["analytical_s"]
    out["numpy_over_compiled"] = numpy_time / out["event_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--duration", type=float, default=None, help="[s] (default: the built-ins' 100 s)")
    args = parser.parse_args()
    env = environment()
    with one_core():
        rows = [pair(name, args.repeat, args.duration) for name in CASES]
    env["load_average_1min_after"] = environment()["load_average_1min"]
    for r in rows:
        print(f"{r['scenario']} ({r['duration_s']:g} s): event level compiled {r['event_s']:.3f} s vs analytical "
              f"{1e3 * r['analytical_s']:.2f} ms = {r['ratio']:.0f}x; event level on the numpy engine "
              f"{r['event_numpy_engine_s']:.2f} s ({r['numpy_over_compiled']:.2f}x the compiled)")
    print(f"load average {env['load_average_1min']} -> {env['load_average_1min_after']}")
    OUT.write_text(json.dumps({"environment": env, "pairs": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
