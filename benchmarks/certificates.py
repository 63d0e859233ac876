"""Delay certificates of the built-in scenarios: sound bound, exact margin, ratio, wall time.

    OMP_NUM_THREADS=1 PYTHONPATH=src .venv/bin/python benchmarks/certificates.py [--baseline OLD_PLATOONLAB]

Every built-in scenario `platoonlab certify` supports (scenarios with the same closed loop
are certified once and listed together), plus N = 12 cases (lpf-trapezoid and pf-trapezoid
with 11 followers), each through `certify_scenario` + `write_certificate_files` (the code
behind `platoonlab certify`, default options) in this process: the reference bound of each
delay class, the exact margin of that class, their ratio, and the wall and CPU time.
Then `platoonlab certify lpf-trapezoid --out ...` end to end as a separate process (start-up,
imports, plots), for 8 and 12 vehicles; with ``--baseline``, the same command of another
installation (e.g. main's `.venv/bin/platoonlab`) timed in the same run as the reference.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from platoonlab.core.errors import InputError
from platoonlab.run.certify import _finite, certify_scenario, closed_loops, write_certificate_files
from platoonlab.scenario.load import library_names, load

EXTRA = (("lpf-trapezoid", ["platoon.followers=11"]), ("pf-trapezoid", ["platoon.followers=11"]))


def _fingerprint(loaded) -> bytes | None:
    try:
        kind, loops, record, _ = closed_loops(loaded)
    except InputError:
        return None
    return b"".join(lp.A0.tobytes() + b"".join(t.matrix.tobytes() for t in lp.terms) for lp in loops) + kind.encode()


def _cases():
    seen: dict[bytes, list[str]] = {}
    cases = []
    for name in library_names():
        loaded = load(name, [])
        if getattr(loaded.scenario, "kind", "platoon") != "platoon":
            continue
        key = _fingerprint(loaded)
        if key is None:
            continue
        if key in seen:
            seen[key].append(name)
            continue
        seen[key] = [name]
        cases.append((name, [], seen[key]))
    for name, sets in EXTRA:
        cases.append((name, sets, [f"{name} {' '.join('--set ' + s for s in sets)}"]))
    return cases


def _num(margin: dict) -> str:
    value = margin["value"]
    if value is None or value == float("inf"):
        return "none (any delay)"
    return (">= " if margin.get("at_least") else "") + f"{value:.4f}"


def _cli(executable: str, args: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run([executable, "certify", *args, "--out", str(Path(tmp) / "c")],
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"command": f"{executable} certify {' '.join(args)} --out DIR", "exit": proc.returncode,
            "wall": wall, "cpu": cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=300.0)
    parser.add_argument("--baseline", help="another platoonlab executable to time on lpf-trapezoid (minutes)")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "certificates.json")
    args = parser.parse_args()
    header = ("| scenario(s) | vehicles | exact, constant [s] (method) | exact, t mod h [s] "
              "| ref. constant [s] (ratio) | ref. rate <= h/2 [s] (ratio) | ref. any rate [s] (ratio) "
              "| simulation brackets exact | wall [s] | CPU [s] |")
    lines = [header, "|---|---:|---|---:|---:|---:|---:|---|---:|---:|"]
    print(header, flush=True)
    rows = []
    for name, sets, names in _cases():
        loaded = load(name, sets)
        with tempfile.TemporaryDirectory() as tmp:
            cpu0, start = time.process_time(), time.perf_counter()
            result = certify_scenario(loaded, horizon=args.horizon)
            write_certificate_files(result, Path(tmp) / "c")
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
        b = {x["delays"]: x for x in result["bounds"]}
        exact = result["exact"]

        def cell(delays):
            x = b[delays]
            ratio = "" if x["ratio"] is None else f" ({x['ratio']:.2f})"
            return f"{x['value']:.4f}{ratio}" + ("" if x["accepted"] else " not accepted")

        method = "closed form" if "closed form" in exact["constant"]["method"] else "crossing search"
        line = (f"| {', '.join(names)} | {result['states'] // 3 + 1} | {_num(exact['constant'])} ({method}) "
                f"| {_num(exact['sampled'])} | {cell('constant')} | {cell('sinusoid')} | {cell('sawtooth')} "
                f"| {'yes' if result['simulation_near_exact']['agrees'] else 'NO'} | {wall:.1f} | {cpu:.1f} |")
        print(line, flush=True)
        lines.append(line)
        result.pop("matrices")
        rows.append({"scenarios": names, "sets": sets, "wall": wall, "cpu": cpu, "result": result})
    cli = [_cli(str(Path(sys.executable).with_name("platoonlab")), ["lpf-trapezoid"]),
           _cli(str(Path(sys.executable).with_name("platoonlab")), ["lpf-trapezoid", "--set", "platoon.followers=11"])]
    if args.baseline:
        cli.append(_cli(args.baseline, ["lpf-trapezoid"]))
    lines += ["", "| command (end to end, separate process) | exit | wall [s] | CPU [s] |", "|---|---:|---:|---:|"]
    for c in cli:
        lines.append(f"| `{c['command']}` | {c['exit']} | {c['wall']:.1f} | {c['cpu']:.1f} |")
        print(lines[-1], flush=True)
    load_avg = os.getloadavg()
    lines.append(f"\nload average at the end: {load_avg[0]:.1f} / {load_avg[1]:.1f} / {load_avg[2]:.1f}")
    print(lines[-1])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(_finite({"horizon": args.horizon, "rows": rows, "cli": cli,
                                            "load_average": load_avg}), indent=2) + "\n")
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
