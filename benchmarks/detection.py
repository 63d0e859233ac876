"""Detection figures of the seed's attack scenarios (issue 4's note).

    .venv/bin/python benchmarks/detection.py [--runs 100]

For every built-in resilient scenario: Monte Carlo over ``runs`` seeds (the scenarios'
10 Hz beacons, 10-50 ms latency, 10 % loss): time to detect per attacked link, false
positives and false-alarm runs, minimum gap and collisions, with and without mitigation.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from platoonlab.analysis.metrics import compute_metrics
from platoonlab.run.runner import execute
from platoonlab.scenario.load import library_names, load


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "detection.json")
    args = parser.parse_args()
    rows = []
    print("| scenario | runs | time to detect (mean / max) [s] | detected runs | false positives "
          "| false-alarm runs | min gap [m] | collisions |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    for name in [n for n in library_names() if n.startswith("resilient-")]:
        out = execute(load(name, [f"runs={args.runs}", "simulation.record_period=0.01"]))
        m = compute_metrics(out.result, 0.1)
        det = m["detection"]
        links = det["attacked_links"]
        ttd = "; ".join(f"{k}: {v['time_to_detect_mean']:.2f} / {v['time_to_detect_max']:.2f}"
                        for k, v in list(links.items())[:3] if v["time_to_detect_mean"] is not None) or "—"
        detected = min((v["detected_runs"] for v in links.values()), default=None)
        row = {"scenario": name, "runs": args.runs, "attacked_links": links,
               "false_positives": det["false_positives"], "false_alarm_runs": det["false_alarm_runs"],
               "min_gap": m["overall"]["min_gap"], "collisions": m["overall"]["collisions"]}
        rows.append(row)
        print(f"| {name} | {args.runs} | {ttd} | {'—' if detected is None else detected} | "
              f"{det['false_positives']} | {det['false_alarm_runs']} | {row['min_gap']:.2f} | {row['collisions']} |",
              flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
