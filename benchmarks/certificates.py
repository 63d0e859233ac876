"""Delay certificates of the seed platoons (issue 5's table).

    .venv/bin/python benchmarks/certificates.py [--horizon 300] [--grouping single]

For the seed platoon (7 followers + leader) on L-P-F, P-F, B-L-F and BR, and the seed's
disturbance case (5 followers, L-P-F): Theorem 1 as printed, the reference Jensen LMI,
the empirical margin (constant delays; the sinusoid family; the sawtooth = sampled-and-held
age, certified by the reference without a rate bound), the exact margin
for one constant delay on every link (characteristic roots), Theorem 2's gamma*
and the reference L2 gain at tau = 0.15 s, next to the exact L2 gain at constant delays,
and the time per LMI solve. Every row comes from `certify_scenario`, the code behind
`platoonlab certify`.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from platoonlab.run.certify import _finite, certify_scenario
from platoonlab.scenario.load import load

SCENARIOS = ("lpf-trapezoid", "pf-trapezoid", "blf-trapezoid", "br-trapezoid", "lpf-disturbance")


def _bound(result: dict, condition: str, delays: str) -> dict:
    return next(b for b in result["bounds"] if b["condition"].startswith(condition) and b["delays"] == delays)


def _num(value) -> str:
    return "unstable" if value is None else f"{value:.3g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=300.0)
    parser.add_argument("--grouping", default="single")
    parser.add_argument("--tau", type=float, default=0.15)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "certificates.json")
    args = parser.parse_args()
    rows = []
    header = ("| scenario | Th. 1 tau* [s] | reference tau* [s] | empirical [s] | exact [s] "
              "| Th. 1 / ref. tau*, sinusoid [s] "
              "| empirical, sinusoid [s] | ref. tau* / empirical, sawtooth [s] "
              "| Th. 2 gamma* | reference gamma | exact gamma (const.) "
              "| s per LMI solve (Th. 1 / ref.) | wall [s] |")
    lines = [header, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    print(header)
    for name in SCENARIOS:
        start = time.perf_counter()
        result = certify_scenario(load(name, []), args.tau, args.horizon, "initial", args.grouping)
        wall = time.perf_counter() - start
        th1, ref = _bound(result, "theorem 1", "constant"), _bound(result, "reference", "constant")
        th1s, refs = _bound(result, "theorem 1", "sinusoid"), _bound(result, "reference", "sinusoid")
        reff = _bound(result, "reference", "sawtooth")
        att = result["attenuation"]
        per_solve = [b["solve_time"] / max(1, b["parameters"].get("solves", 1)) for b in (th1, ref)]
        line = (f"| {name} | {th1['value']:.3f} | {ref['value']:.3f} | {result['empirical']['constant']:.3f} "
                f"| {result['exact_constant']:.3f} "
                f"| {th1s['value']:.3f} / {refs['value']:.3f} | {result['empirical']['sinusoid_bound']:.3f} "
                f"| {reff['value']:.3f} / {result['empirical']['sawtooth_bound']:.3f} "
                f"| {att['theorem2']['value']:.2g} | {att['reference']['value']:.3g} "
                f"| {_num(att['exact_at_constant_delays'])} | {per_solve[0]:.2f} / {per_solve[1]:.2f} | {wall:.0f} |")
        print(line, flush=True)
        lines.append(line)
        result.pop("matrices")
        rows.append({"scenario": name, "wall": wall, "result": result})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(_finite({"tau": args.tau, "horizon": args.horizon, "grouping": args.grouping,
                                            "rows": rows}), indent=2) + "\n")
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
