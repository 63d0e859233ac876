"""LTE-V2X Mode 4: the event level (network/cv2x/event.py) against the analytical model of Gonzalez-Martin
et al. (IEEE TVT 2019), written independently in tests/network/cv2x_reference.py (issue 30's target: each
of the four error types within 3 points at two densities and two rates of the paper).

The paper's Section VI case (4 sub-channels, QPSK r 0.7 in 10 RBs, 190 bytes, 20 dBm, P_sen -90.5 dBm,
WINNER+ B1, 3 dB shadowing) at 100 / 200 vehicles/km and 10 / 20 Hz on the 2 km ring, ``--runs`` runs of
``--duration`` s after 2 s: per error type (and the PDR) the mean and the largest absolute deviation over
0-500 m (25 m bins) [points], the CBR of both, and the largest deviation's binomial standard error (the
packets of a bin are not independent: SPS keeps a pair's resources for 5-15 / 10-30 reservations, so this
is a lower bound on the noise). Both against the authors' own simulation of these cases (Veins; the curves
of the paper's validation figures, benchmarks/data/gm2019_veins_errors.csv) at 25-475 m, the event level
interpolated between its bin centres. ``--diagnose``: how regular the reuse of a resource is (the model's
eq. 14-15 take the interferers as independent): per vehicle, the vehicles sharing its resource 512-1000 m
ahead (beyond a receiver at 362 m), their mean, variance and P(at least one) against 1 - exp(-mean), the
value if they were independent. Writes benchmarks/results/cv2x_agreement.json.

    cd benchmarks && PYTHONPATH=../src:.. ../.venv/bin/python cv2x_agreement.py [--runs 4] [--duration 8] [--diagnose]
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np
from engines import environment

HERE = Path(__file__).resolve().parent
OUT = HERE / "results" / "cv2x_agreement.json"
PAPER_SIMULATION = HERE / "data" / "gm2019_veins_errors.csv"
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


def paper_simulation() -> dict:
    """{(veh/km, Hz): {"distance": (D,), "hd" .. "col": (D,) shares}} of the paper's own simulation."""
    lines = [line for line in PAPER_SIMULATION.read_text().splitlines() if not line.startswith("#")]
    out: dict = {}
    for row in csv.DictReader(lines):
        case = out.setdefault((int(row["veh_per_km"]), int(row["hz"])), {n: [] for n in ("distance", *NAMES[:4])})
        case["distance"].append(float(row["distance"]))
        for n in NAMES[:4]:
            case[n].append(float(row[n]) / 100.0)
    return {k: {n: np.array(v) for n, v in case.items()} for k, case in out.items()}


def against_simulation(row: dict, simulation: dict) -> dict:
    """Mean / max |event - simulation| and |model - simulation| per error type at 25-475 m [points]."""
    from tests.network import cv2x_reference as ref

    sim = simulation[(row["veh_per_km"], row["hz"])]
    keep = (sim["distance"] >= 25) & (sim["distance"] <= 475)
    d = sim["distance"][keep]
    model = ref.model(row["veh_per_km"] / 1000.0, row["hz"], distances=d)
    out = {}
    for name in ("hd", "sen", "pro", "col"):
        event = np.interp(d, row["distance"], row[name]["event"])
        e, m = 100 * np.abs(event - sim[name][keep]), 100 * np.abs(model[name] - sim[name][keep])
        out[name] = {"event_mean": float(e.mean()), "event_max": float(e.max()), "model_mean": float(m.mean()),
                     "model_max": float(m.max())}
    return out


def reuse_regularity(beta: float, lam: int, seed: int, duration: float = 8.0) -> dict:
    """Vehicles sharing a vehicle's resource 512-1000 m ahead, sampled once per RRI after 2 s."""
    from platoonlab.network.cv2x.event import Sidelink
    from platoonlab.network.cv2x.params import SidelinkMode4

    radio = SidelinkMode4(density=beta, rri=1.0 / lam)
    V = int(round(2000 * beta))
    x, spacing = np.arange(V) * (2000.0 / V), 2000.0 / V
    ahead = np.arange(1, V) * spacing
    zone = np.flatnonzero((ahead >= 512) & (ahead < 1000)) + 1  # offsets
    counts = []
    link = Sidelink(radio, V, np.random.default_rng(seed), ring=2000.0)
    first = int(round(2.0 / radio.slot))
    for t in range(first + int(round(duration / radio.slot))):
        link.subframe(t, x)
        if t >= first and t % radio.rri_slots == 0:
            res = link.state.resource
            counts.append((res[(np.arange(V)[:, None] + zone[None, :]) % V] == res[:, None]).sum(axis=1))
    c = np.concatenate(counts)
    return {"veh_per_km": round(beta * 1000), "hz": lam, "mean": float(c.mean()), "var": float(c.var()),
            "p_at_least_one": float(np.mean(c >= 1)), "independent": float(1 - np.exp(-c.mean()))}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--duration", type=float, default=8.0)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--diagnose", action="store_true")
    args = parser.parse_args()
    env = environment()
    rows = [case(beta, lam, args.runs, args.duration, args.seed) for beta, lam in CASES]
    simulation = paper_simulation()
    for r in rows:
        r["against_paper_simulation"] = against_simulation(r, simulation)
    reuse = [reuse_regularity(beta, lam, args.seed) for beta, lam in CASES if beta == 0.2] if args.diagnose else []
    env["load_average_1min_after"] = environment()["load_average_1min"]
    print(f"{args.runs} runs x {args.duration:g} s, mean / max |event - model| over 0-500 m [points]")
    print("| veh/km, Hz | " + " | ".join(n.upper() for n in NAMES) + " | CBR event / model |")
    for r in rows:
        cells = [f"{r[n]['mean']:.2f} / {r[n]['max']:.2f}" for n in NAMES]
        cbr = f"{r['cbr_event']:.3f} / {r['cbr_model']:.3f}"
        print(f"| {r['veh_per_km']}, {r['hz']} | " + " | ".join(cells) + f" | {cbr} |")
    for r in rows:
        print(f"{r['veh_per_km']}, {r['hz']}: COL worst at {r['col']['worst_at_m']:g} m (signed mean "
              f"{r['col']['signed_mean']:+.2f}, binomial se {r['col']['worst_binomial_se']:.2f}), "
              f"{r['wall_s']:.0f} s wall")
    print("against the paper's own simulation, 25-475 m, mean / max [points]: event level | model")
    for r in rows:
        sim = r["against_paper_simulation"]
        cells = [f"{sim[n]['event_mean']:.2f} / {sim[n]['event_max']:.2f} vs "
                 f"{sim[n]['model_mean']:.2f} / {sim[n]['model_max']:.2f}" for n in ("hd", "sen", "pro", "col")]
        print(f"| {r['veh_per_km']}, {r['hz']} | " + " | ".join(cells) + " |")
    for u in reuse:
        print(f"{u['veh_per_km']}, {u['hz']}: vehicles sharing the resource 512-1000 m ahead: mean {u['mean']:.3f}, "
              f"var {u['var']:.3f}, P(>= 1) {u['p_at_least_one']:.3f} (independent: {u['independent']:.3f})")
    print(f"load average {env['load_average_1min']} -> {env['load_average_1min_after']}")
    args.out.parent.mkdir(exist_ok=True)
    args.out.write_text(json.dumps({"environment": env, "runs": args.runs, "duration_s": args.duration,
                                    "seed": args.seed, "cases": rows, "reuse": reuse}, indent=1) + "\n")


if __name__ == "__main__":
    main()
