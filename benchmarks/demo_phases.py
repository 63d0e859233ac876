"""Where the demo's platoon run spends its time: `platoonlab run lpf-trapezoid` in this process,
its phases timed by wrapping the functions that do them.

    .venv/bin/python benchmarks/demo_phases.py OUT_DIR

Prints the phases (seconds) as one JSON line. Used by ``demo_time.py`` inside each fresh
clone; a phase a revision does not have is left out.
"""

from __future__ import annotations

import functools
import importlib
import json
import sys
import time

START = time.perf_counter()
import platoonlab.cli as cli  # noqa: E402

TIMES = {"import cli": time.perf_counter() - START}
# (module, function, phase): where the phase is looked up at call time
PHASES = [("platoonlab.engine", "simulate", "simulate"),
          ("platoonlab.report.plots", "write_plots", "PNG figures"),
          ("platoonlab.report.platoon_figures", "build_figures", "interactive figures"),
          ("platoonlab.report.birdseye", "write_animation", "animation"),
          ("platoonlab.run.render", "write_report", "report (figures and page)")]


def wrap(module: str, name: str, phase: str) -> None:
    try:
        owner = importlib.import_module(module)
        inner = getattr(owner, name)
    except (ImportError, AttributeError):
        return

    @functools.wraps(inner)
    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            TIMES[phase] = TIMES.get(phase, 0.0) + time.perf_counter() - start

    setattr(owner, name, timed)


def main() -> None:
    for phase in PHASES:
        wrap(*phase)
    sys.argv = ["platoonlab", "run", "lpf-trapezoid", "--out", sys.argv[1], "--force"]
    try:
        cli.main()
    except SystemExit as exc:
        if exc.code:
            raise
    TIMES["process"] = time.perf_counter() - START
    print(json.dumps({k: round(v, 3) for k, v in TIMES.items()}))


if __name__ == "__main__":
    main()
