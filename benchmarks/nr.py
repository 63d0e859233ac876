"""The NR-V2X Mode 2 sidelink (issue 30): its cost in the platoon loop, its event level against its
analytical level, and the full density sweep.

- In one process pinned to one core (engines.one_core): one run (8 vehicles, 100 s, compiled engine,
  analytical level) of lpf-trapezoid-80211p, lpf-trapezoid-lte-mode4 and lpf-trapezoid-nr-mode2, and of
  cacc-sinusoid-80211p, cacc-sinusoid-lte-mode4 and the latter with network.channel.mode=nr-mode2, the
  three of a family alternated call by call after a warm-up, medians of ``--repeat``: the issue's
  target, a sidelink within 3x of 802.11p;
- the event level (network/cv2x/event.py, 2 runs x 8 s after 2 s on the 2 km ring) against the analytical
  level (network/cv2x/analytical.py) at 100 / 200 vehicles/km and 10 / 20 Hz (30 kHz, 2 sub-channels of
  10 PRBs), and at 15 and 60 kHz: mean and max absolute deviation of PDR(d) over 0-500 m (25 m bins) [points];
- ``--sweep``: the built-in campaign cacc-density-sweep in full (3 channels x 5 densities x 4 runs, 2
  processes) into a scratch folder: its wall time and summary (PDR and worst spacing error per point).

Writes benchmarks/results/nr.json.

    cd benchmarks && PYTHONPATH=../src:.. ../.venv/bin/python nr.py [--repeat 7] [--sweep] [--no-agreement]
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from engines import environment, one_core, simulation

OUT = Path(__file__).resolve().parent / "results" / "nr.json"
# (reference, its overrides, [(sidelink, overrides), ...]) run alternated call by call
FAMILIES = [("lpf-trapezoid-80211p", [], [("lpf-trapezoid-lte-mode4", []), ("lpf-trapezoid-nr-mode2", [])]),
            ("cacc-sinusoid-80211p", [], [("cacc-sinusoid-lte-mode4", []),
                                          ("cacc-sinusoid-lte-mode4", ["network.channel.mode=nr-mode2"])])]


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def platoon(repeat: int) -> list[dict]:
    rows = []
    for ref_name, ref_set, sidelinks in FAMILIES:
        reference, _ = simulation(ref_name, ["runs=1", *ref_set], "compiled")
        measured = [simulation(name, ["runs=1", *overrides], "compiled")[0] for name, overrides in sidelinks]
        for fn in [reference, *measured]:  # warm-up (kernels, the sidelinks' tables)
            fn()
        walls = [[] for _ in range(len(measured) + 1)]
        for _ in range(repeat):
            for wall, fn in zip(walls, [reference, *measured]):
                wall.append(timed(fn))
        ref_s = statistics.median(walls[0])
        for (name, overrides), wall in zip(sidelinks, walls[1:]):
            rows.append({"reference": ref_name, "sidelink": " ".join([name, *overrides]), "reference_s": ref_s,
                         "sidelink_s": statistics.median(wall), "reference_all_s": walls[0], "sidelink_all_s": wall,
                         "ratio": statistics.median(wall) / ref_s})
    return rows


def agreement() -> list[dict]:
    from platoonlab.network.cv2x.analytical import errors
    from platoonlab.network.cv2x.event import error_rates, highway_experiment
    from platoonlab.network.cv2x.nr import SidelinkNrMode2

    cases = [(0.1, 10, 30, 2), (0.2, 10, 30, 2), (0.1, 20, 30, 2), (0.2, 20, 30, 2), (0.1, 10, 15, 5),
             (0.1, 10, 60, 1)]
    rows = []
    for beta, lam, scs, subchannels in cases:
        radio = SidelinkNrMode2(density=beta, rri=1.0 / lam, scs_khz=scs, subchannels=subchannels)
        start = time.perf_counter()
        result = highway_experiment(radio, runs=2, duration=8.0, seed=11)
        wall = time.perf_counter() - start
        measured, model = error_rates(result), errors(radio, result["distance"])
        row = {"veh_per_km": beta * 1000, "hz": lam, "scs_khz": scs, "subchannels": subchannels, "wall_s": wall,
               "cbr_event": result["busy_ratio"], "cbr_model": model.cbr}
        for name in ("hd", "sen", "pro", "col", "pdr"):
            deviation = 100 * np.abs(measured[name] - getattr(model, name))
            row[name] = {"mean": float(deviation.mean()), "max": float(deviation.max())}
        rows.append(row)
        print(f"{beta * 1000:g} veh/km {lam} Hz {scs} kHz x {subchannels}: PDR mean {row['pdr']['mean']:.2f} "
              f"max {row['pdr']['max']:.2f} points, CBR {row['cbr_event']:.3f} / {row['cbr_model']:.3f} "
              f"({wall:.1f} s)", flush=True)
    return rows


def sweep() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sweep"
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "platoonlab.cli", "sweep", "cacc-density-sweep", "--out",
                               str(out), "--jobs", "2"], capture_output=True, text=True)
        wall = time.perf_counter() - start
        if done.returncode != 0:
            raise SystemExit(done.stdout + done.stderr)
        rows = [{"channel": r["network.channel"], "density": float(r["network.channel.density"]),
                 "pdr": float(r["pdr_mean"]), "spacing_error_max": float(r["spacing_error_max_mean"]),
                 "spacing_error_max_ci": [float(r["spacing_error_max_ci_low"]), float(r["spacing_error_max_ci_high"])]}
                for r in csv.DictReader((out / "summary.csv").open())]
        plots = sorted(p.name for p in (out / "plots").glob("*.png"))
    return {"wall_s": wall, "rows": rows, "plots": plots, "output": done.stdout[-2000:]}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--sweep", action="store_true")
    parser.add_argument("--no-agreement", action="store_true", help="the platoon runs only (and --sweep)")
    args = parser.parse_args()
    env = environment()
    with one_core():
        rows = platoon(args.repeat)
        for row in rows:
            print(f"{row['sidelink']}: {1e3 * row['sidelink_s']:.2f} ms vs {row['reference']} "
                  f"{1e3 * row['reference_s']:.2f} ms = {row['ratio']:.2f}x", flush=True)
        agree = [] if args.no_agreement else agreement()
    out = {"environment": env, "platoon": rows, "event_vs_analytical": agree}
    if args.sweep:
        out["density_sweep"] = sweep()
        print(f"density sweep: {out['density_sweep']['wall_s']:.1f} s", flush=True)
        for r in out["density_sweep"]["rows"]:
            print(f"  {r['channel']:45s} {r['density']:5g} veh/km: PDR {r['pdr']:.4f}, "
                  f"spacing error max {r['spacing_error_max']:.3f} m")
    env["load_average_1min_after"] = environment()["load_average_1min"]
    print(f"load average {env['load_average_1min']} -> {env['load_average_1min_after']}")
    if args.no_agreement and OUT.exists():  # keep the agreement (and sweep) measured before
        before = json.loads(OUT.read_text())
        out["event_vs_analytical"] = before.get("event_vs_analytical", [])
        out.setdefault("density_sweep", before.get("density_sweep"))
        out["environment_before"] = before.get("environment")
    OUT.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
