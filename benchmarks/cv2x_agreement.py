"""LTE-V2X Mode 4: the event level (network/cv2x/event.py) against the analytical model of Gonzalez-Martin
et al. (IEEE TVT 2019), written independently in tests/network/cv2x_reference.py (issue 30's target: each
of the four error types within 3 points at two densities and two rates of the paper).

The paper's Section VI case (4 sub-channels, QPSK r 0.7 in 10 RBs, 190 bytes, 20 dBm, P_sen -90.5 dBm,
WINNER+ B1, 3 dB shadowing) at 100 / 200 vehicles/km and 10 / 20 Hz on the 2 km ring, ``--runs`` runs of
``--duration`` s after 2 s: per error type (and the PDR) the mean and the largest absolute deviation over
0-500 m (25 m bins) [points], the CBR of both, and the largest deviation's binomial standard error (the
packets of a bin are not independent: SPS keeps a pair's resources for 5-15 / 10-30 reservations, so this
is a lower bound on the noise). Writes benchmarks/results/cv2x_agreement.json.

    cd benchmarks && PYTHONPATH=../src:.. ../.venv/bin/python cv2x_agreement.py [--runs 4] [--duration 8]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from engines import environment

OUT = Path(__file__).resolve().parent / "results" / "cv2x_agreement.json"
CASES = [(0.1, 10), (0.2, 10), (0.1, 20), (0.2, 20)]
NAMES = ("hd", "sen", "pro", "col", "pdr")


def case(beta: float, lam: int, runs: int, duration: float, seed: int) -> dict:
    from platoonlab.network.cv2x.event import error_rates, highway_experiment
    from platoonlab.network.cv2x.params import SidelinkMode4
    from tests.network import cv2x_reference as ref

    start = time.perf_counter()
    result = highway_experiment(SidelinkMode4(density=beta, rri=1.0 / lam), runs=runs, duration=duration, seed=seed)
    wall = time.perf_counter() - start
    measured = error_rates(result)
    model = ref.model(beta, lam, distances=result["distance"])
    packets = result["counts"].sum(axis=0)
    row = {"veh_per_km": round(beta * 1000), "hz": lam, "wall_s": wall, "packets_min": int(packets.min()),
           "cbr_event": result["busy_ratio"], "cbr_model": float(model["cbr"]), "distance": result["distance"].tolist()}
    for name in NAMES:
        deviation = 100.0 * (measured[name] - model[name])
        worst = int(np.argmax(np.abs(deviation)))
        p = measured[name][worst]
        row[name] = {"mean": float(np.abs(deviation).mean()), "max": float(np.abs(deviation).max()),
                     "signed_mean": float(deviation.mean()), "worst_at_m": float(result["distance"][worst]),
                     "worst_binomial_se": float(100.0 * np.sqrt(p * (1 - p) / packets[worst])),
                     "event": measured[name].tolist(), "model": model[name].tolist()}
    return row


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--duration", type=float, default=8.0)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    env = environment()
    rows = [case(beta, lam, args.runs, args.duration, args.seed) for beta, lam in CASES]
    env["load_average_1min_after"] = environment()["load_average_1min"]
    print(f"{args.runs} runs x {args.duration:g} s, mean / max |event - model| over 0-500 m [points]")
    print("| veh/km, Hz | " + " | ".join(n.upper() for n in NAMES) + " | CBR event / model |")
    for r in rows:
        cells = [f"{r[n]['mean']:.2f} / {r[n]['max']:.2f}" for n in NAMES]
        print(f"| {r['veh_per_km']}, {r['hz']} | " + " | ".join(cells) + f" | {r['cbr_event']:.3f} / {r['cbr_model']:.3f} |")
    for r in rows:
        print(f"{r['veh_per_km']}, {r['hz']}: COL worst at {r['col']['worst_at_m']:g} m (signed mean "
              f"{r['col']['signed_mean']:+.2f}, binomial se {r['col']['worst_binomial_se']:.2f}), {r['wall_s']:.0f} s wall")
    print(f"load average {env['load_average_1min']} -> {env['load_average_1min_after']}")
    args.out.parent.mkdir(exist_ok=True)
    args.out.write_text(json.dumps({"environment": env, "runs": args.runs, "duration_s": args.duration,
                                    "seed": args.seed, "cases": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
