"""The quick start's wall time: `make demo` on a fresh clone (cold), then again in it (warm).

    python benchmarks/demo_time.py [--repeats 3] [--rev HEAD] [--out benchmarks/results/demo_time.json]

Each repeat clones revision ``--rev`` of this checkout (committed files only) into a
temporary folder and times, in that clone:

- ``install``: ``make .venv/.report`` (the venv, the installer, platoonlab and its [report] extra);
- ``run cold``: the rest of ``make demo`` (the platoon run, its report: first import of every
  module, first Numba compilation of the kernel into the empty cache of the new clone);
- ``make demo`` cold = install + run cold;
- ``make demo`` warm: ``make demo`` again (nothing installed, the Numba cache filled).

The reference, timed in the same repeat: a bare ``python -m venv`` plus ``pip install numpy``
(the same pip, index and disk as the demo's install) -- ratios against it cancel part of the
machine's load. The machine is shared: the 1-minute load average is recorded beside every
figure; the table gives medians over the repeats.

Stdlib only (run it with any Python 3.11+); the platoon run's own phases are timed inside
the warm clone by ``demo_phases.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# The clone must not find the project's Numba cache, nor a cache directory set for another use.
CLEAN_ENV = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "VIRTUAL_ENV", "PYTHONPATH")}


def load() -> float:
    return round(os.getloadavg()[0], 2)


def timed(command: list[str], cwd: Path) -> dict:
    """Wall time of ``command`` in ``cwd`` and the load average just before it."""
    before = load()
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, env=CLEAN_ENV, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"{' '.join(command)} failed in {cwd} (exit {done.returncode}):\n{done.stderr[-2000:]}")
    return {"wall_s": round(wall, 3), "load_1min": before, "stdout": done.stdout}


def reference(tmp: Path) -> dict:
    """A bare venv and `pip install numpy`: what any pip-based quick start pays at least."""
    venv = tmp / "ref-venv"
    start = time.perf_counter()
    before = load()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], env=CLEAN_ENV, check=True, capture_output=True)
    subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", "--disable-pip-version-check", "numpy"],
                   env=CLEAN_ENV, check=True, capture_output=True)
    wall = time.perf_counter() - start
    shutil.rmtree(venv)
    return {"wall_s": round(wall, 3), "load_1min": before}


def one_repeat(rev: str, tmp: Path) -> dict:
    clone = tmp / "clone"
    subprocess.run(["git", "clone", "--quiet", "--no-checkout", str(ROOT), str(clone)], check=True)
    subprocess.run(["git", "checkout", "--quiet", rev], cwd=clone, check=True)
    out = {"reference": reference(tmp)}
    out["install"] = timed(["make", ".venv/.report"], clone)
    out["run_cold"] = timed(["make", "demo"], clone)
    out["demo_warm"] = timed(["make", "demo"], clone)
    out["phases_warm"] = phases(clone)
    if not (clone / "runs" / "demo" / "report.html").is_file():
        sys.exit(f"make demo wrote no report.html in {clone}")
    out["plots"] = sorted(p.name for p in (clone / "runs" / "demo" / "plots").iterdir())
    for step in ("install", "run_cold", "demo_warm"):
        out[step].pop("stdout")
    out["demo_cold"] = {"wall_s": round(out["install"]["wall_s"] + out["run_cold"]["wall_s"], 3),
                        "load_1min": out["install"]["load_1min"]}
    shutil.rmtree(clone)
    return out


def phases(clone: Path) -> dict | None:
    """The warm run's phases, timed inside the clone's venv (None for a revision without them)."""
    probe = Path(__file__).with_name("demo_phases.py")
    done = subprocess.run([str(clone / ".venv" / "bin" / "python"), str(probe), str(clone / "runs" / "phases")],
                          cwd=clone, env=CLEAN_ENV, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1]) if done.returncode == 0 else None


STEPS = [("reference", "reference: python -m venv + pip install numpy"),
         ("install", "install: make .venv/.report"),
         ("run_cold", "run cold: first import, Numba compile, report"),
         ("demo_cold", "make demo, fresh clone (install + run cold)"),
         ("demo_warm", "make demo again (warm)")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rev", default="HEAD", help="the revision to clone (default: HEAD)")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "demo_time.json")
    args = parser.parse_args()
    rev = subprocess.run(["git", "rev-parse", "--short", args.rev], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout.strip()
    repeats = []
    for r in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="demo-time-") as tmp:
            repeats.append(one_repeat(rev, Path(tmp)))
        print(f"repeat {r + 1}/{args.repeats}: " + ", ".join(f"{k} {repeats[-1][k]['wall_s']:.1f} s"
                                                            for k, _ in STEPS), flush=True)
    medians = {k: statistics.median(rep[k]["wall_s"] for rep in repeats) for k, _ in STEPS}
    loads = [rep[k]["load_1min"] for rep in repeats for k, _ in STEPS]
    print(f"\nrevision {rev}, {args.repeats} fresh clones, load average {min(loads):.2f}-{max(loads):.2f}")
    print(f"{'step':<50} {'median [s]':>11} {'vs reference':>13}")
    for key, label in STEPS:
        print(f"{label:<50} {medians[key]:>11.1f} {medians[key] / medians['reference']:>13.2f}")
    with_phases = [rep["phases_warm"] for rep in repeats if rep["phases_warm"]]
    if with_phases:
        print("\nwarm run, phases (median) [s]: " + ", ".join(
            f"{k} {statistics.median(p[k] for p in with_phases):.2f}" for k in with_phases[0]))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "revision": rev, "python": platform.python_version(), "machine": platform.machine(),
        "cpus": len(os.sched_getaffinity(0)), "date": time.strftime("%Y-%m-%d %H:%M"),
        "median_s": medians, "load_1min_range": [min(loads), max(loads)], "repeats": repeats}, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
