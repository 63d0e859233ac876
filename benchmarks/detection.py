"""Detection figures: the seed's steady-formation attack scenarios, and both detectors under
the seed's manoeuvre (issue 14).

    .venv/bin/python benchmarks/detection.py [--runs 100] [--part builtins|manoeuvre|all] [--topology lpf br]

``builtins``: every built-in resilient scenario (Algorithm 1 as printed, steady formation),
Monte Carlo over ``runs`` seeds: time to detect per attacked link, false positives and
false-alarm runs, minimum gap and collisions, with and without mitigation.

``manoeuvre``: the trapezoid leader of lpf-trapezoid (20 -> 30 -> 20 m/s at 1 m/s^2,
accelerating over 10-20 s and braking over 60-70 s), 10 Hz beacons, 10-50 ms latency, 10 %
loss, mitigation on, L-P-F and BR, ``runs`` seeds, for ``detector = "seed"`` and
``"predictive"``: no attack, the seed's attacks (spoofing v3 +3.5 m/s^2, falsification v4
+5 m, spoofing all, DoS v3, burst) and a replay of vehicle 3's state 1 s old. Spoofing,
falsification and replay start at t = 65 s, in the middle of the braking (the seed's
70 s is the end of it); DoS and burst keep the seed's schedule (from t = 2 s). Per case:
false-alarm runs, false positives, detection rate over (run, attacked link), runs with
every attacked link detected, time to detect mean / max (from the attack's start: an
upper bound of the time from the first changed beacon), collisions and minimum gap. The
honest runs of the predictive detector (no attack, DoS, burst) also give the calibration
of its allowance D(h) = D0 + J h: the largest command change an honest innovation implies,
per range of the gap h.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from platoonlab.analysis.metrics import MetricsAccumulator, compute_metrics
from platoonlab.control import predictive_detection as predictive
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.platoon.run import execute
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import library_names, load

TRAPEZOID = ('leader={type="trapezoid",v_initial=20.0,v_cruise=30.0,v_final=20.0,accel=1.0,decel=1.0,'
             't_start=10.0,cruise_time=40.0}')
# attack -> (built-in it starts from, overrides)
ATTACKS = {
    "none": ("resilient-nominal-{topo}", []),
    "spoofing v3": ("resilient-spoofing-v3-{topo}", ["attacks.0.start=65.0"]),
    "falsification v4": ("resilient-falsification-v4-{topo}", ["attacks.0.start=65.0"]),
    "spoofing all": ("resilient-spoofing-all-{topo}", ["attacks.0.start=65.0"]),
    "dos v3": ("resilient-dos-v3-{topo}", []),
    "burst": ("resilient-burst-{topo}", []),
    "replay v3": ("resilient-nominal-{topo}", ['attacks=[{type="replay",targets=[3],start=65.0,lag=1.0}]']),
}
HONEST = ("none", "dos v3", "burst")
GAP_BINS = (0.0, 0.15, 0.25, 0.35, 0.55, 1.05, 5.0)  # [s]
CHUNK = 20  # runs per simulation call (memory: records every 0.01 s)


class Calibration:
    """Collects (h, implied command change) of every new beacon on flaggable links while
    the predictive detector runs on the numpy engine (the kernel's calibration probe,
    control/predictive_kernels.py: implied_changes, reads the arrays the detector is given)."""

    def __init__(self):
        self.samples: list[np.ndarray] = []
        self._original = predictive.PredictiveResilientConsensus.step

    def __enter__(self):
        original = self._original
        kernels = predictive._kernels()

        def wrapped(controller, view, sensors, state):
            h, implied = np.empty(state.last_gen.shape), np.empty(state.last_gen.shape)
            kernels.implied_changes(controller.can_flag, controller.kernel_arrays(state),
                                    np.moveaxis(view.sender, 0, -1), np.asarray(view.age, dtype=float), sensors.time,
                                    h, implied)
            seen = ~np.isnan(h)
            if seen.any():
                self.samples.append(np.stack([h[seen], implied[seen]]))
            return original(controller, view, sensors, state)

        predictive.PredictiveResilientConsensus.step = wrapped
        return self

    def __exit__(self, *exc):
        predictive.PredictiveResilientConsensus.step = self._original

    def table(self) -> list[dict]:
        h, d = np.concatenate(self.samples, axis=1) if self.samples else np.zeros((2, 0))
        rows = []
        for lo, hi in zip(GAP_BINS[:-1], GAP_BINS[1:]):
            s = (h > lo) & (h <= hi)
            if s.any():
                rows.append({"gap": [lo, hi], "beacons": int(s.sum()), "implied_max": float(d[s].max()),
                             "implied_p999": float(np.quantile(d[s], 0.999)),
                             "gap_max": float(h[s].max())})
        return rows


def run_case(topo: str, attack: str, detector: str, runs: int, extra=(), engine: str = "compiled") -> dict:
    """engine "numpy" for the calibration (its probe wraps the numpy engine's detect)."""
    name, sets = ATTACKS[attack]
    sets = [TRAPEZOID, "simulation.record_period=0.01", f"controller.detector={detector}", *sets]
    if detector == "predictive":
        sets += list(extra)  # e.g. controller.predictive.command_rate=3.5
    loaded = load(name.format(topo=topo), sets)
    model = replace(build_model(loaded), engine=engine)
    keys = run_keys(loaded.scenario.seed, runs)
    acc = MetricsAccumulator(0.1)
    ran = None
    for first in range(0, runs, CHUNK):
        result = simulate(model, keys[first:first + CHUNK])
        ran = result.engine
        acc.add(result)
        del result
    m = acc.finish()
    det = m["detection"]
    row = {"topology": topo, "attack": attack, "detector": detector, "engine": ran, "runs": runs,
           "false_alarm_runs": det["false_alarm_runs"], "false_positives": det["false_positives"],
           "false_positive_links": det["false_positive_links"],
           "collisions": m["overall"]["collisions"], "min_gap": m["overall"]["min_gap"],
           "effect": "none", "detection": "n/a"}
    if det["attacks"]:
        a = det["attacks"][0]
        row["effect"], row["detection"] = a["effect"], a["detection"]
    return row


def _fmt(x, spec=".2f"):
    return "—" if x is None else format(x, spec)


def manoeuvre(runs: int, topologies=("lpf", "br"), attacks=tuple(ATTACKS), detectors=("seed", "predictive"),
              extra=()) -> dict:
    rows, calibration = [], {}
    print("| topology | attack | detector | effect | false-alarm runs | false positives | detection rate "
          "| runs all links detected | time to detect mean / max [s] | collisions | min gap [m] | wall [s] |")
    print("|---|---|---|---|---:|---:|---:|---:|---|---:|---:|---:|")
    for topo in topologies:
        cal = Calibration()
        for attack in attacks:
            for detector in detectors:
                start = time.perf_counter()
                if detector == "predictive" and attack in HONEST:
                    with cal:
                        row = run_case(topo, attack, detector, runs, extra, engine="numpy")
                else:
                    row = run_case(topo, attack, detector, runs, extra)
                row["wall"] = time.perf_counter() - start
                rows.append(row)
                d = row["detection"]
                rate, alld, ttd = ("n/a",) * 3
                if isinstance(d, dict):
                    rate = f"{d['detected']}/{d['of']}"
                    alld = f"{d['runs_all_links_detected']}/{runs}"
                    ttd = f"{_fmt(d['time_to_detect_mean'])} / {_fmt(d['time_to_detect_max'])}"
                print(f"| {topo} | {attack} | {detector} | {row['effect']} | {row['false_alarm_runs']}/{runs} | "
                      f"{row['false_positives']} | {rate} | {alld} | {ttd} | {row['collisions']} | "
                      f"{row['min_gap']:.2f} | {row['wall']:.0f} |", flush=True)
        calibration[topo] = cal.table()
    print("\nHonest innovations of the predictive detector (no attack, DoS, burst): implied command change")
    print("| topology | gap h [s] | beacons | largest h [s] | implied D, max [m/s^2] | 99.9 % | allowance D0 + J h at the bin's top |")
    print("|---|---|---:|---:|---:|---:|---:|")
    spec = load("resilient-nominal-lpf").scenario.controller.predictive
    for topo, table in calibration.items():
        for r in table:
            allow = spec.command_change + spec.command_rate * r["gap_max"]
            print(f"| {topo} | ({r['gap'][0]}, {r['gap'][1]}] | {r['beacons']} | {r['gap_max']:.2f} | "
                  f"{r['implied_max']:.3f} | {r['implied_p999']:.3f} | {allow:.2f} |")
    return {"rows": rows, "calibration": calibration,
            "allowance": {"D0": spec.command_change, "J": spec.command_rate}}


def builtins(runs: int) -> list[dict]:
    rows = []
    print("| scenario | runs | time to detect (mean / max) [s] | detected runs | false positives "
          "| false-alarm runs | min gap [m] | collisions |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    for name in [n for n in library_names() if n.startswith("resilient-") and "manoeuvre" not in n]:
        out = execute(load(name, [f"runs={runs}", "simulation.record_period=0.01"]))
        m = compute_metrics(out.result, 0.1)
        det = m["detection"]
        links = det["attacked_links"]
        ttd = "; ".join(f"{k}: {v['time_to_detect_mean']:.2f} / {v['time_to_detect_max']:.2f}"
                        for k, v in list(links.items())[:3] if v["time_to_detect_mean"] is not None) or "—"
        detected = min((v["detected_runs"] for v in links.values()), default=None)
        row = {"scenario": name, "runs": runs, "attacked_links": links,
               "false_positives": det["false_positives"], "false_alarm_runs": det["false_alarm_runs"],
               "min_gap": m["overall"]["min_gap"], "collisions": m["overall"]["collisions"]}
        rows.append(row)
        print(f"| {name} | {runs} | {ttd} | {'—' if detected is None else detected} | "
              f"{det['false_positives']} | {det['false_alarm_runs']} | {row['min_gap']:.2f} | {row['collisions']} |",
              flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--part", choices=("builtins", "manoeuvre", "all"), default="all")
    parser.add_argument("--topology", choices=("lpf", "br"), nargs="*", default=["lpf", "br"])
    parser.add_argument("--attack", choices=tuple(ATTACKS), nargs="*", default=list(ATTACKS))
    parser.add_argument("--detector", choices=("seed", "predictive"), nargs="*", default=["seed", "predictive"])
    parser.add_argument("--set", dest="extra", action="append", default=[],
                        help="an override of the predictive detector's runs, e.g. controller.predictive.command_rate=3.5")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.part in ("builtins", "all"):
        (args.out / "detection.json").write_text(json.dumps(builtins(args.runs), indent=2) + "\n")
    if args.part in ("manoeuvre", "all"):
        suffix = "" if len(args.topology) == 2 else "_" + "_".join(args.topology)
        if args.extra or len(args.attack) < len(ATTACKS) or len(args.detector) < 2:
            suffix += "_variant"
        table = manoeuvre(args.runs, args.topology, args.attack, args.detector, args.extra)
        table["overrides"] = args.extra
        (args.out / f"detection_manoeuvre{suffix}.json").write_text(json.dumps(table, indent=2) + "\n")


if __name__ == "__main__":
    main()
