"""The property test of issue 27: thousands of generated scenarios and option strings, every
kind (platoon, DMPC platoon, junction, manoeuvre) and command (run, sweep, certify, compare, validate,
the others), run in-process through the command line: 0 internal errors, 0 tracebacks,
0 hangs (60 s), exit 2 with one line and nothing half-written, and no exit-0 run whose
metrics are non-finite or meaningless (tests/property/checks.py says which).

The cases are tests/property/generate.py's, seeded by their index: a failure names its case,
and `python -m tests.property.generate N` shows it. The first QUICK run in the default
selection, up to IN_SUITE as slow tests (CI runs them); all TOTAL (>= 2000) are run by
`benchmarks/hostile.py --property`, which reports how many behaved and how long they took.
"""

from __future__ import annotations

import faulthandler
import os
import random
import signal
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from tests.property.checks import HANG, exit_faults, result_faults
from tests.property.generate import Case, _options, case

QUICK = 40
#: The suite runs the first IN_SUITE (the rest of them slow); benchmarks/hostile.py --property
#: runs all TOTAL and reports the counts and the time (the suite's budget: ~1 s a case).
IN_SUITE = 200
TOTAL = 2100
#: [vehicle-steps] the sanity bound during the test: a mutation that makes a job huge is refused
#: up front (exit 2) instead of running for minutes (run/scale.py: PLATOONLAB_MAX_WORK).
MAX_WORK = "3e6"

runner = CliRunner()


class Hung(BaseException):
    """Raised by the alarm in the command that outlived :data:`HANG`."""


def _alarm(signum, frame):
    raise Hung()


def run_case(index: int, folder: Path, monkeypatch, seen: dict | None = None) -> list[str]:
    """Case ``index`` run in ``folder``: its faults (empty: it behaved); ``seen`` gets its exit code."""
    c = case(index)
    for name, data in c.files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    before = {p.relative_to(folder).as_posix() for p in folder.rglob("*")}
    argv = [a.replace("{dir}", str(folder)) for a in c.argv]
    out = Path(c.out.replace("{dir}", str(folder))) if c.out else None
    fresh_out = out is not None and not os.path.lexists(out)  # (False for a name too long: no fresh folder)
    fresh_out = fresh_out and len(out.name.encode()) <= 255
    monkeypatch.chdir(folder)  # the default run folders (runs/...) land here too
    monkeypatch.setenv("PLATOONLAB_MAX_WORK", MAX_WORK)
    monkeypatch.delenv("PLATOONLAB_DEBUG", raising=False)
    previous = signal.signal(signal.SIGALRM, _alarm)
    faulthandler.dump_traceback_later(HANG * 3, exit=True)  # a hang that no alarm can interrupt
    start = time.perf_counter()
    try:
        signal.setitimer(signal.ITIMER_REAL, HANG)
        result = runner.invoke(app, argv)
    except Hung:
        return [f"hung (> {HANG:.0f} s): case {index}: {c.kind} {c.base}, mutations {c.mutations}, argv "
                f"{[a[:100] for a in argv]}"]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        faulthandler.cancel_dump_traceback_later()
        signal.signal(signal.SIGALRM, previous)
    took = time.perf_counter() - start
    if seen is not None:
        seen["exit"] = result.exit_code
    faults = exit_faults(result, took, out if fresh_out else None, before, folder)
    if result.exit_code == 0 and fresh_out:
        faults += result_faults(c.command, c.kind, out, argv)
    if faults:
        faults.append(f"case {index}: {c.kind} {c.base}, mutations {c.mutations}, argv "
                      f"{[a[:100] for a in argv]}, stderr {result.stderr[-400:]!r}")
    return faults


def warm_up(folder: Path) -> None:
    """Every engine variant the cases meet compiled once, untimed: a first compilation
    (5-8 s each on a quiet machine, minutes when 2 cores serve 10 jobs) is no hang, and an
    alarm inside the compiler would leave numba's state broken for the cases after it."""
    from tests.property.generate import BASES

    for name in [b for bases in BASES.values() for b in bases]:
        runner.invoke(app, ["run", name, "--no-report", "--set", "simulation.duration=0.3", "--set", "runs=1",
                            "--out", str(folder / name)])
    runner.invoke(app, ["compare", "lpf-trapezoid", "--set", "simulation.duration=0.3", "--out",
                        str(folder / "compare"), *[x for c in ("acc", "cacc", "ploeg", "flatbed", "consensus")
                                                   for x in ("-c", c)]])


@pytest.fixture(scope="session")
def compiled(tmp_path_factory):
    warm_up(tmp_path_factory.mktemp("warm"))


@pytest.mark.parametrize("index", range(QUICK))
def test_a_generated_command_line_behaves(index: int, tmp_path: Path, monkeypatch, compiled):
    faults = run_case(index, tmp_path, monkeypatch)
    assert not faults, "\n".join(faults)


@pytest.mark.slow
@pytest.mark.parametrize("index", range(QUICK, IN_SUITE))
def test_a_generated_command_line_behaves_slow(index: int, tmp_path: Path, monkeypatch, compiled):
    faults = run_case(index, tmp_path, monkeypatch)
    assert not faults, "\n".join(faults)


def test_the_cases_cover_every_kind_and_command():
    """The generator reaches what the issue asks for, in the slow selection's proportions."""
    cases = [case(i) for i in range(0, TOTAL, 7)]
    assert {c.kind for c in cases} == {"platoon", "dmpc", "junction", "manoeuvre"}
    commands = {c.command for c in cases}
    assert {"run", "sweep", "certify", "compare", "validate"} <= commands
    assert {(c.kind, c.command) for c in cases} >= {(k, "sweep") for k in ("platoon", "dmpc", "junction", "manoeuvre")}
    rng, groupings = random.Random(0), set()
    for i in range(300):  # certify's option strings alone (few cases are certify's)
        opts = _options(rng, Case(i, "platoon", "lpf-trapezoid", "certify", []))
        groupings |= {opts[opts.index("--grouping") + 1]} if "--grouping" in opts else set()
    assert {"single", "common", "per-link"} <= groupings
    assert sum(bool(c.mutations) for c in cases) > 0.8 * len(cases)
    assert case(123).argv == case(123).argv  # seeded: the same case every time
