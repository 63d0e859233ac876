"""Compile the kernels the suite runs, once, before the tests start (``make test``).

Numba keeps compiled kernels on disk, keyed on the package's sources (core/jit.py), so a
clean clone, or any edit of the package, compiles them again. Under ``pytest -n 3`` the
three workers (and the subprocesses of the CLI and golden tests) would each compile the
same kernels at the same time, since none finds another's on disk before it is written:
the medium of the 802.11p frame level alone took ~90 s in three workers at once. Here two
processes (one per core) compile them apart: every built-in for one second of simulated
time on each engine it runs on, the frame level's stand-alone experiment and the C-V2X
sidelink's event level (no built-in runs it); the tests then load the machine code from disk.

Not a test: a built-in that fails here is reported on one line and left to the suite.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARES = 2
# Built-ins whose kernels take longest to compile (the frame-level medium): one process
# takes them first, so the two do not compile the same medium at once.
HEAVY = ("cacc-sinusoid-80211p-frame", "cacc-sinusoid-80211p-50-background")
# The manoeuvre tick (manoeuvres/tick.py: one kernel for every manoeuvre built-in, ~45 s of
# CPU): the other process takes it first, so that neither meets a manoeuvre built-in before
# its kernel is on disk.
SECOND_FIRST = ("join-back",)
# Kernels no built-in compiles, per process (each share's last): the sidelink's event level
# (its medium in the tick, and the step the numpy loop calls; ~23 s) and the manoeuvre tick
# on SUMO's vehicle update (a manoeuvre in SUMO; ~34 s), each where it evens the two
# processes out (measured cold: 134 s and 178 s with both in the second).
EXTRA = ((("cacc-sinusoid-lte-mode4", ["network.channel.level=event"]),), (("split", ["backend.type=sumo"]),))


def shares(names: list[str]) -> list[list[str]]:
    heavy = [n for n in HEAVY if n in names]
    second = [n for n in SECOND_FIRST if n in names]
    rest = [n for n in names if n not in heavy and n not in second]
    out = [list(heavy), list(second)] + [[] for _ in range(SHARES - 2)]
    for i, name in enumerate(rest):
        out[(i + 1) % SHARES].append(name)
    return out


def warm(names: list[str], frame_experiment: bool, extra=()) -> None:
    from platoonlab.run.pipeline import execute
    from platoonlab.scenario.load import load

    if frame_experiment:  # tests/network/test_frame.py's stand-alone medium
        from platoonlab.network.radio.frame import line_experiment
        from platoonlab.network.radio.params import Radio80211p

        for model in ("threshold", "nist"):
            line_experiment(Radio80211p(level="frame", error_model=model), 2, 700.0, 10.0, 1.0, seed=7,
                            offsets=[0.0, 0.05])
    for name, more in [(n, []) for n in names] + list(extra):
        sets = ["runs=1", "simulation.duration=1", *more]
        try:
            loaded = [load(name, sets)]
            if type(loaded[0].scenario).__name__ == "Scenario":  # a platoon: the numpy loop too
                loaded.append(load(name, sets + ["simulation.engine=numpy"]))
            for one in loaded:
                execute(one)
        except (Exception, SystemExit) as exc:  # the suite reports it; warming goes on
            print(f"warm_kernels: {name}: {type(exc).__name__}: {exc}", file=sys.stderr)


def main() -> int:
    if sys.argv[1:2] == ["--share"]:
        share = int(sys.argv[2])
        warm(sys.argv[3:], frame_experiment=share == 0, extra=EXTRA[share])
        return 0
    sys.path.insert(0, str(ROOT))
    from platoonlab.scenario.load import library_names

    start = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, __file__, "--share", str(i), *names], cwd=ROOT)
             for i, names in enumerate(shares(sorted(library_names())))]
    for proc in procs:
        proc.wait()
    print(f"warm_kernels: kernels ready in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
