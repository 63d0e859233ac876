"""The user's path in seconds: `platoonlab run NAME` (report included) and `platoonlab compare`,
each as a user types it (a fresh process, output piped), against the simulation time the
same process reports (the run's manifest ``elapsed_seconds``: the reference measured in the
same run). What the issue-26 target bounds is the rest: import, folder, figures, page.

    .venv/bin/python benchmarks/user_path.py [--names a,b,...] [--repeat 1] [--out results/user_path.json]

Per command: wall time, simulation time, and overhead = wall - simulation (for compare:
the sum of its runs' simulation times). The load average is recorded beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "platoonlab.cli"]
DEFAULT = ("lpf-trapezoid", "cacc-sinusoid", "resilient-falsification-v4-br", "junction-seed-5g", "dmpc-paper")
COMPARE = ("cacc-sinusoid", ("acc", "cacc", "ploeg"))


def _timed(args: list[str]) -> tuple[float, str]:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": ""}
    start = time.perf_counter()
    done = subprocess.run(CLI + args, capture_output=True, text=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - start
    if done.returncode:
        raise SystemExit(f"{' '.join(args)} failed ({done.returncode}): {done.stderr[-800:]}")
    return wall, done.stdout + done.stderr


def _elapsed(folder: Path) -> float:
    return float(json.loads((folder / "manifest.json").read_text())["elapsed_seconds"])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--names", default=",".join(DEFAULT))
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--no-compare", action="store_true")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _timed(["run", "lpf-trapezoid", "--out", str(tmp / "warm"), "--set", "simulation.duration=2"])  # caches
        for name in [n for n in args.names.split(",") if n]:
            for _ in range(args.repeat):
                folder = tmp / name
                load = os.getloadavg()[0]
                wall, _ = _timed(["run", name, "--out", str(folder), "--force"])
                sim = _elapsed(folder)
                rows.append({"command": f"run {name}", "wall": round(wall, 2), "simulation": round(sim, 2),
                             "overhead": round(wall - sim, 2), "load": round(load, 2)})
                print(json.dumps(rows[-1]), flush=True)
        if not args.no_compare:
            name, controllers = COMPARE
            for _ in range(args.repeat):
                folder = tmp / "compare"
                load = os.getloadavg()[0]
                wall, _ = _timed(["compare", name, "--out", str(folder), "--force"]
                                 + [a for c in controllers for a in ("-c", c)])
                sim = sum(_elapsed(folder / "runs" / c) for c in controllers)
                rows.append({"command": f"compare {name} " + " ".join(f"-c {c}" for c in controllers),
                             "wall": round(wall, 2), "simulation": round(sim, 2), "overhead": round(wall - sim, 2),
                             "load": round(load, 2)})
                print(json.dumps(rows[-1]), flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"rows": rows, "cpus": os.cpu_count()}, indent=1) + "\n")


if __name__ == "__main__":
    main()
