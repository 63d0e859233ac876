"""The user's path in seconds: `platoonlab run NAME` (report included) and `platoonlab compare`,
each as a user types it (a fresh process, output piped), against the simulation time the
same process reports (the run's manifest ``elapsed_seconds``: the reference measured in the
same run). What the issue-26 target bounds is the rest: import, folder, figures, page.

    .venv/bin/python benchmarks/user_path.py [--names a,b,...|all] [--repeat 1] [--out results/user_path.json]

Per command: wall time, simulation time, and overhead = wall - simulation (for compare:
the sum of its runs' simulation times). The load average is recorded beside them.
``--names all`` runs every built-in; one that fails is recorded with its error and the
rest go on. With ``--repeat`` > 1 the summary sorts the built-ins by median overhead.
``--baseline SRC`` (another checkout's ``src/``, e.g. from ``git archive``) alternates it
with this one, command by command, so that both meet the same load; each row says which
(``variant``) and the child's CPU time (user + sys, ``cpu``) beside its wall time.
``--current SRC`` runs this variant from a snapshot too (a run of every built-in takes long,
and an edit of the checkout meanwhile would invalidate its Numba cache mid-run).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "platoonlab.cli"]
DEFAULT = ("lpf-trapezoid", "cacc-sinusoid", "resilient-falsification-v4-br", "junction-seed-5g", "dmpc-paper")
COMPARE = ("cacc-sinusoid", ("acc", "cacc", "ploeg"))


class CommandFailed(RuntimeError):
    pass


def _timed(args: list[str], src: str | None = None) -> tuple[float, float]:
    """(wall, CPU user + sys) of one fresh process; ``src``: a checkout's src/ put first on the path."""
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": ""}
    if src is not None:
        env["PYTHONPATH"] = src
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(CLI + args, capture_output=True, text=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode:
        raise CommandFailed(f"{' '.join(args)} failed ({done.returncode}): {done.stderr.strip()[-300:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _elapsed(folder: Path) -> float:
    return float(json.loads((folder / "manifest.json").read_text())["elapsed_seconds"])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--names", default=",".join(DEFAULT))
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--no-compare", action="store_true")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--baseline", default=None, help="another checkout's src/, alternated with this one")
    parser.add_argument("--current", default=None,
                        help="this variant's src/ (e.g. `git archive HEAD src`: edits during a long run do not reach it)")
    args = parser.parse_args()
    names = [n for n in args.names.split(",") if n]
    if names == ["all"]:
        from platoonlab.scenario.load import library_names

        names = library_names()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        variants = [("current", args.current)] + ([("baseline", args.baseline)] if args.baseline else [])
        for _, src in variants:  # caches (Numba's is per source file: one per checkout)
            _timed(["run", "lpf-trapezoid", "--out", str(tmp / "warm"), "--force", "--set", "simulation.duration=2"], src)
        for name in names:
            for _ in range(args.repeat):
                for variant, src in variants:
                    folder = tmp / name
                    load = os.getloadavg()[0]
                    try:
                        wall, cpu = _timed(["run", name, "--out", str(folder), "--force"], src)
                    except CommandFailed as failed:
                        rows.append({"command": f"run {name}", "variant": variant, "error": str(failed),
                                     "load": round(load, 2)})
                        print(json.dumps(rows[-1]), flush=True)
                        continue
                    sim = _elapsed(folder)
                    rows.append({"command": f"run {name}", "variant": variant, "wall": round(wall, 2),
                                 "cpu": round(cpu, 2), "simulation": round(sim, 2), "overhead": round(wall - sim, 2),
                                 "load": round(load, 2)})
                    print(json.dumps(rows[-1]), flush=True)
        if not args.no_compare:
            name, controllers = COMPARE
            for _ in range(args.repeat):
                for variant, src in variants:
                    folder = tmp / "compare"
                    load = os.getloadavg()[0]
                    wall, cpu = _timed(["compare", name, "--out", str(folder), "--force"]
                                       + [a for c in controllers for a in ("-c", c)], src)
                    sim = sum(_elapsed(folder / "runs" / c) for c in controllers)
                    rows.append({"command": f"compare {name} " + " ".join(f"-c {c}" for c in controllers),
                                 "variant": variant, "wall": round(wall, 2), "cpu": round(cpu, 2),
                                 "simulation": round(sim, 2), "overhead": round(wall - sim, 2), "load": round(load, 2)})
                    print(json.dumps(rows[-1]), flush=True)
    _summary(rows)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"rows": rows, "cpus": os.cpu_count()}, indent=1) + "\n")


def _summary(rows: list[dict]) -> None:
    """Min / median overhead per command, largest median first (stderr, beside the JSON rows)."""
    by_command: dict[str, list[dict]] = {}
    for row in rows:
        if "overhead" in row:
            by_command.setdefault(f"{row['command']} [{row.get('variant', 'current')}]", []).append(row)
    table = []
    for command, runs in by_command.items():
        over = sorted(r["overhead"] for r in runs)
        sim = sorted(r["simulation"] for r in runs)
        table.append((statistics.median(over), over[0], statistics.median(sim), len(runs), command))
    print("median / min overhead [s], median simulation [s], repeats, command", file=sys.stderr)
    for median, low, sim, count, command in sorted(table, reverse=True):
        print(f"{median:6.2f} {low:6.2f} {sim:7.2f} {count:2d}  {command}", file=sys.stderr)
    for row in rows:
        if "error" in row:
            print(f"failed: {row['error']}", file=sys.stderr)


if __name__ == "__main__":
    main()
