"""Bad input gives exactly one ``error:`` line naming the file and the field, exit code 2,
no traceback, and no run folder (nor a hidden partial one) left behind.

Each case builds a broken scenario / CSV / override / command line in a temporary folder
and states the substrings the message must contain (the file, then the field).
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest
import tomli_w
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.scenario.load import library_text

BUILTIN = "lpf-trapezoid"
SHORT = ["--set", "simulation.duration=2"]  # for built-ins; the scenario files below already have it

BASE = tomllib.loads(library_text(BUILTIN))
BASE["simulation"]["duration"] = 2.0


# --------------------------------------------------------------------------- helpers
@dataclass
class Bad:
    target: str  # scenario file or built-in name
    args: list[str] = field(default_factory=list)  # extra command-line arguments
    expect: list[str] = field(default_factory=list)  # substrings of the error line (file, field, ...)


def scenario(tmp: Path, change: Callable[[dict], None] | None = None, name: str = "s.toml") -> Path:
    data = copy.deepcopy(BASE)
    if change is not None:
        change(data)
    path = tmp / name
    path.write_text(tomli_w.dumps(data))
    return path


def put(dotted: str, value):
    """A change setting ``a.b.c = value`` in the scenario."""
    def change(data: dict) -> None:
        *parents, last = dotted.split(".")
        node = data
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = value
    return change


def drop(dotted: str):
    def change(data: dict) -> None:
        *parents, last = dotted.split(".")
        node = data
        for part in parents:
            node = node[part]
        del node[last]
    return change


def field_case(dotted: str, value, *expect: str):
    """The scenario with ``dotted = value``; the message names the file and ``expect``."""
    def make(tmp: Path) -> Bad:
        path = scenario(tmp, put(dotted, value))
        return Bad(str(path), expect=[str(path), *expect])
    return make


def text_case(text: str, *expect: str):
    def make(tmp: Path) -> Bad:
        path = tmp / "s.toml"
        path.write_text(text)
        return Bad(str(path), expect=[str(path), *expect])
    return make


# A custom matrix (8 vehicles) in which vehicle 3 listens to nobody: unreachable from the leader.
UNREACHABLE = [[0.0] * 8 for _ in range(8)]
for _i in range(1, 8):
    UNREACHABLE[_i][0] = 1.0
UNREACHABLE[3][0] = 0.0

PRESCRIBED = {"type": "prescribed", "delay": {"type": "constant", "value": 0.1}}


SCENARIO_CASES: dict[str, Callable[[Path], Bad]] = {
    # --- syntax, keys and types
    "malformed TOML": text_case(library_text(BUILTIN) + "\n[simulation\nx = 1\n", "malformed TOML", "line"),
    "not UTF-8": lambda tmp: Bad(str(_write(tmp / "s.toml", b"name = \"\xff\xfe\"\n")),
                                 expect=[str(tmp / "s.toml"), "UTF-8"]),
    "missing file": lambda tmp: Bad(str(tmp / "nope.toml"), expect=[str(tmp / "nope.toml"), "cannot read"]),
    "a folder": lambda tmp: Bad(str(_mkdir(tmp / "dir.toml")), expect=[str(tmp / "dir.toml"), "cannot read"]),
    "unknown key, top level": field_case("colour", "red", ": colour:", "unknown key"),
    "unknown key, nested": field_case("simulation.foo", 1, "simulation.foo", "unknown key"),
    "unknown key, inside a union member": field_case("leader.speeed", 3.0, "leader.speeed", "unknown key"),
    "unknown key with a line break": field_case("simulation.bad\nkey", 1, "simulation.bad", "key: unknown key"),
    "unknown key, inline table": field_case("network.latency", {"type": "constant", "value": 0.0, "jitter": 1.0},
                                            "network.latency.jitter", "unknown key"),
    "missing field": lambda tmp: _with(tmp, drop("leader.v_cruise"), "leader.v_cruise", "missing"),
    "missing section": lambda tmp: _with(tmp, drop("controller"), ": controller:", "missing"),
    "wrong type, string for float": field_case("simulation.dt", "fast", "simulation.dt", "fast"),
    "wrong type, float for int": field_case("platoon.followers", 2.5, "platoon.followers"),
    "wrong type, table for list": field_case("controller.gains", {"a": 1}, "controller.gains"),
    "wrong type, inside a plain union": field_case("platoon.lag", "slow", "platoon.lag:", "slow"),
    "wrong type, list item of a plain union": field_case("platoon.lag", [0.5] * 4 + ["x"] + [0.5] * 3,
                                                         "platoon.lag[4]"),
    "list of the wrong length": field_case("platoon.lag", [0.5, 0.5], "platoon.lag", "8 values"),
    "gains of the wrong length": field_case("controller.gains", [1.0, 2.0], "controller.gains"),
    "unknown union type": field_case("leader.type", "warp", "leader.type", "warp"),
    "unknown phase keyword": field_case("network.phase", "wobbly", "network.phase", "wobbly"),
    "schema version": field_case("schema_version", 2, "schema_version"),
    "non-finite number": field_case("platoon.initial.speed", float("inf"), "platoon.initial.speed", "finite"),
    "nan": field_case("controller.gains", [float("nan"), 2.0, 0.5], "controller.gains[0]", "finite"),
    # --- periods and steps
    "negative period": field_case("network.period", -0.1, "network.period", "greater than 0"),
    "zero period": field_case("network.period", 0.0, "network.period"),
    "infinite period": field_case("network.period", float("inf"), "network.period", "finite"),
    "zero step": field_case("simulation.dt", 0.0, "simulation.dt"),
    "absurdly small step": field_case("simulation.dt", 1e-300, "simulation.duration", "steps"),
    "period longer than the run": field_case("network.period", 1e300, "network.period", "longer than the whole run"),
    "latency longer than the run": field_case("network.latency", {"type": "uniform", "low": 0.0, "high": 1e300},
                                              "network.latency", "longer than the whole run"),
    "prescribed delay longer than the run": field_case(
        "network", {"type": "prescribed", "delay": {"type": "constant", "value": 1e6}},
        "network.delay", "longer than the whole run"),
    "too many followers": field_case("platoon.followers", 100_000_000, "platoon.followers", "2000"),
    "recording that cannot fit": field_case("runs", 10_000_000, "runs", "GiB"),
    "negative step": field_case("simulation.dt", -0.01, "simulation.dt"),
    "zero duration": field_case("simulation.duration", 0.0, "simulation.duration"),
    "negative record period": field_case("simulation.record_period", -0.1, "simulation.record_period"),
    "period not a multiple of dt": field_case("network.period", 0.015, "network.period", "multiple"),
    "duration not a multiple of dt": field_case("simulation.duration", 2.005, "simulation.duration", "multiple"),
    "record period not a multiple of dt": field_case("simulation.record_period", 0.015,
                                                     "simulation.record_period", "multiple"),
    "phase list of the wrong length": field_case("network.phase", [0.0, 0.01], "network.phase", "8 offsets"),
    "phase not a multiple of dt": field_case("network.phase", [0.0, 0.005] + [0.0] * 6, "network.phase[1]",
                                             "multiple"),
    "negative latency": field_case("network.latency", {"type": "constant", "value": -0.01},
                                   "network.latency.value"),
    "uniform latency high < low": field_case("network.latency", {"type": "uniform", "low": 0.2, "high": 0.1},
                                             "network.latency", "high"),
    # --- topology and links
    "leader unreachable (custom matrix)": field_case("topology", {"type": "custom", "matrix": UNREACHABLE},
                                                     "topology.matrix", "reachable", "3"),
    "custom matrix of the wrong size": field_case("topology", {"type": "custom", "matrix": [[0, 0], [1, 0]]},
                                                  "topology.matrix", "8x8"),
    "custom topology without matrix": field_case("topology", {"type": "custom"}, "topology.matrix"),
    "negative custom weight": field_case("topology", {"type": "custom", "matrix": [[0.0] * 8] + [
        [-1.0] + [0.0] * 7] * 7}, "topology.matrix"),
    "beacon link override, no such link": field_case(
        "network.links", [{"receiver": 3, "sender": 5, "loss": {"type": "none"}}], "network.links[0]", "3 <- 5"),
    "second link override, no such link": field_case(
        "network.links", [{"receiver": 2, "sender": 1, "loss": {"type": "none"}},
                          {"receiver": 1, "sender": 7, "loss": {"type": "none"}}], "network.links[1]", "1 <- 7"),
    "link override, negative index": field_case(
        "network.links", [{"receiver": -1, "sender": 0}], "network.links[0].receiver"),
    "controller link override, no such link": field_case(
        "controller.links", [{"receiver": 1, "sender": 7, "gains": [1.0, 2.0, 0.5]}], "controller.links[0]"),
    "prescribed link override, no such link": field_case(
        "network", {**PRESCRIBED, "links": [{"receiver": 2, "sender": 6, "delay": {"type": "constant", "value": 0}}]},
        "network.links[0]", "2 <- 6"),
    "random-walk delay initial > bound": field_case(
        "network", {"type": "prescribed", "delay": {"type": "random-walk", "initial": 0.3, "step": 0.01,
                                                    "bound": 0.2}}, "network.delay.initial"),
    # --- other cross-field checks
    "u_min above u_max": field_case("platoon.u_min", 3.0, "platoon.u_min"),
    "disturbance on a vehicle that does not exist": field_case(
        "disturbances", [{"type": "constant", "vehicles": [9], "value": 1.0}], "disturbances[0].vehicles"),
    "braking leader v_final above speed": field_case(
        "leader", {"type": "emergency-braking", "speed": 20.0, "t_brake": 1.0, "decel": 5.0, "v_final": 25.0},
        "leader.v_final"),
}


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _mkdir(path: Path) -> Path:
    path.mkdir()
    return path


def _with(tmp: Path, change, *expect: str) -> Bad:
    path = scenario(tmp, change)
    return Bad(str(path), expect=[str(path), *expect])


# --------------------------------------------------------------------------- CSV traces
# Every kind of trace: (scenario change pointing at the CSV, value column, scenario field).
TRACES = {
    "leader speed": (lambda f: put("leader", {"type": "trace", "file": f}), "speed", "leader.file"),
    "beacon latency": (lambda f: put("network.latency", {"type": "trace", "file": f}), "latency",
                       "network.latency.file"),
    "link latency": (lambda f: put("network.links", [{"receiver": 1, "sender": 0,
                                                       "latency": {"type": "trace", "file": f}}]),
                     "latency", "network.links[0].latency.file"),
    "prescribed delay": (lambda f: put("network", {"type": "prescribed", "delay": {"type": "trace", "file": f}}),
                         "delay", "network.delay.file"),
    "disturbance": (lambda f: put("disturbances", [{"type": "trace", "vehicles": [2], "file": f}]), "value",
                    "disturbances[0].file"),
}

GOOD_ROWS = "0,0.02\n1,0.03\n2,0.02\n3,0.01\n"

# (CSV text with {v} for the value column, expected column, expected detail); None = file is missing.
CSV_PROBLEMS = {
    "missing value column": ("time,wrong\n" + GOOD_ROWS, "{v}", "missing column"),
    "missing time column": ("t,{v}\n" + GOOD_ROWS, "time", "missing column"),
    "missing value": ("time,{v}\n0,0.02\n1,\n2,0.02\n", "{v}", "row 3: missing value"),
    "short row": ("time,{v}\n0,0.02\n1\n2,0.02\n", "{v}", "row 3: missing value"),
    "missing time": ("time,{v}\n0,0.02\n,0.01\n2,0.02\n", "time", "row 3: missing value"),
    "not a number": ("time,{v}\n0,0.02\n1,fast\n2,0.02\n", "{v}", "'fast'"),
    "time not a number": ("time,{v}\n0,0.02\none,0.01\n", "time", "'one'"),
    "not finite": ("time,{v}\n0,0.02\n1,nan\n2,0.02\n", "{v}", "finite"),
    "non-monotonic time": ("time,{v}\n0,0.02\n2,0.03\n1,0.02\n", "time", "row 4: time is not strictly increasing"),
    "repeated time": ("time,{v}\n0,0.02\n1,0.03\n1,0.02\n", "time", "increasing"),
    "line numbers count comments": ("# a trace\n\ntime,{v}\n0,0.02\n1,x\n", "{v}", "row 5"),
    "header only": ("time,{v}\n", "time", "two rows"),
    "empty": ("# nothing\n", "", "empty"),
    "missing file": (None, "", "cannot read"),
}

# Negative values are refused for latencies, delays and speeds, not for disturbances.
NONNEGATIVE = {"leader speed", "beacon latency", "link latency", "prescribed delay"}


def _csv_case(trace: str, problem: str):
    change, column, scenario_field = TRACES[trace]

    def make(tmp: Path) -> Bad:
        csv = tmp / "data" / "trace.csv"
        csv.parent.mkdir()
        text, col, detail = CSV_PROBLEMS[problem] if problem != "negative" else (
            "time,{v}\n0,0.02\n1,-0.5\n", "{v}", "row 3: must be >= 0")
        path = scenario(tmp, change("data/trace.csv"))
        if text is None:  # the scenario names a file that is not there: name the scenario and its field
            return Bad(str(path), expect=[str(path), scenario_field, str(csv), detail])
        csv.write_text(text.format(v=column))
        expect = [str(csv.resolve()), detail.format(v=column)]
        if col:
            expect.insert(1, f": {col.format(v=column)}:")
        return Bad(str(path), expect=expect)

    return make


CSV_CASES = {f"{trace} CSV, {problem}": _csv_case(trace, problem) for trace in TRACES for problem in CSV_PROBLEMS}
CSV_CASES.update({f"{trace} CSV, negative": _csv_case(trace, "negative") for trace in sorted(NONNEGATIVE)})


# --------------------------------------------------------------------------- overrides, names, options
def _override(item: str, *expect: str, target: str = BUILTIN):
    return lambda tmp: Bad(target, args=["--set", item], expect=[f"builtin:{target}", *expect])


OVERRIDE_CASES = {
    "--set without =": _override("simulation.duration", "--set", "simulation.duration", "key=value"),
    "--set with an empty key": _override("=3", "--set", "empty"),
    "--set with an empty part": _override("simulation..dt=0.1", "--set", "simulation..dt"),
    "--set through a number": _override("simulation.dt.x=1", "--set simulation.dt.x", "not a table"),
    "--set through a string": _override("name.x=1", "--set name.x", "not a table"),
    "--set list index not a number": _override("controller.gains.x.y=1", "--set controller.gains.x.y",
                                               "list index"),
    "--set list index out of range": _override("controller.gains.7=1", "--set controller.gains.7", "out of range"),
    "--set unknown key": _override("simulation.speed=3", "simulation.speed", "unknown key"),
    "--set wrong type": _override("simulation.duration=abc", "simulation.duration", "abc"),
    "--set negative": _override("simulation.duration=-1", "simulation.duration", "greater than 0"),
    "--set infinite": _override("simulation.duration=inf", "simulation.duration", "finite"),
    "--set period off the grid": _override("network.period=0.015", "network.period", "multiple"),
    "--set zero runs": _override("runs=0", "runs"),
    "--set on a file": lambda tmp: Bad(str(p := scenario(tmp)), args=["--set", "network.period=0"],
                                       expect=[str(p), "network.period"]),
}

OTHER_CASES = {
    "unknown built-in": lambda tmp: Bad("no-such-scenario", expect=["'no-such-scenario'", "platoonlab list"]),
    "unknown option": lambda tmp: Bad(BUILTIN, args=["--bogus"], expect=["platoonlab", "--bogus"]),
    "option without its value": lambda tmp: Bad(BUILTIN, args=["--set"], expect=["--set", "requires an argument"]),
    "extra argument": lambda tmp: Bad(BUILTIN, args=["extra"], expect=["extra"]),
}

CASES = {**SCENARIO_CASES, **CSV_CASES, **OVERRIDE_CASES, **OTHER_CASES}


# --------------------------------------------------------------------------- the checks
runner = CliRunner()


def short(case: Bad) -> list[str]:
    return [] if case.target.endswith(".toml") else SHORT


def assert_one_error_line(code: int, stdout: str, stderr: str, expect: list[str]) -> str:
    assert code == 2, f"exit code {code}, stderr: {stderr!r}"
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].strip(), f"not one line on stderr: {stderr!r}"
    line = lines[0]
    assert line.startswith("error: "), line
    for part in expect:
        assert part in line, f"{part!r} not in {line!r}"
    assert "Traceback" not in stdout + stderr
    return line


def assert_no_run_folder(out: Path) -> None:
    assert not out.exists(), f"{out} was created"
    if out.parent.exists():
        leftovers = [p.name for p in out.parent.iterdir() if ".partial" in p.name or p.name.startswith(".")]
        assert not leftovers, leftovers


@pytest.fixture
def tmp(tmp_path: Path) -> Path:
    return tmp_path.resolve()


@pytest.mark.parametrize("name", list(CASES))
def test_run_reports_one_line(name: str, tmp: Path):
    case = CASES[name](tmp)
    out = tmp / "runs" / "out"
    args = ["run", case.target, "--out", str(out), "--no-report", *short(case), *case.args]
    if name == "option without its value":  # the option must come last to lack its value
        args = ["run", case.target, "--out", str(out), *case.args]
    result = runner.invoke(app, args)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert_one_error_line(result.exit_code, result.stdout, result.stderr, case.expect)
    assert_no_run_folder(out)


@pytest.mark.parametrize("name", [n for n in CASES if n not in OTHER_CASES or n == "unknown built-in"])
def test_validate_reports_one_line(name: str, tmp: Path):
    case = CASES[name](tmp)
    result = runner.invoke(app, ["validate", case.target, *short(case), *case.args])
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert_one_error_line(result.exit_code, result.stdout, result.stderr, case.expect)


@pytest.mark.parametrize("args, expect", [
    (["frobnicate"], ["frobnicate"]),
    (["run"], ["platoonlab run", "target"]),
    (["show", "no-such-scenario"], ["'no-such-scenario'"]),
    (["show"], ["platoonlab show"]),
    (["list", "--bogus"], ["platoonlab list", "--bogus"]),
    (["schema", "--out"], ["--out"]),
    (["report"], ["platoonlab report"]),
    (["--bogus"], ["--bogus"]),
], ids=" ".join)
def test_command_line_mistakes(args: list[str], expect: list[str]):
    result = runner.invoke(app, args)
    assert_one_error_line(result.exit_code, result.stdout, result.stderr, expect)


def test_schema_out_in_missing_folder(tmp: Path):
    target = tmp / "no" / "such" / "schema.json"
    result = runner.invoke(app, ["schema", "--out", str(target)])
    assert_one_error_line(result.exit_code, result.stdout, result.stderr, [str(target), "--out"])


@pytest.mark.parametrize("make", ["file", "file-parent"])
def test_run_out_that_cannot_be_a_folder(make: str, tmp: Path):
    blocker = tmp / "blocker"
    blocker.write_text("not a folder\n")
    out = blocker if make == "file" else blocker / "run"
    result = runner.invoke(app, ["run", BUILTIN, "--out", str(out), "--no-report", "--force", *SHORT])
    assert_one_error_line(result.exit_code, result.stdout, result.stderr, [str(out), "--out"])
    assert blocker.read_text() == "not a folder\n"
    assert [p.name for p in tmp.iterdir()] == ["blocker"]


@pytest.mark.parametrize("out", [".", ".."])
def test_run_out_dot(out: str, tmp: Path, monkeypatch):
    work = tmp / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    result = runner.invoke(app, ["run", BUILTIN, "--out", out, "--force", "--no-report", *SHORT])
    assert_one_error_line(result.exit_code, result.stdout, result.stderr, ["--out", "not . or .."])
    assert [p.name for p in tmp.iterdir()] == ["work"] and list(work.iterdir()) == []


def test_force_refuses_to_replace_a_folder_that_is_not_a_run(tmp: Path):
    out = tmp / "precious"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work\n")
    result = runner.invoke(app, ["run", BUILTIN, "--out", str(out), "--force", "--no-report", *SHORT])
    assert_one_error_line(result.exit_code, result.stdout, result.stderr, [str(out), "--out", "thesis.tex", "did not write"])
    assert (out / "thesis.tex").read_text() == "years of work\n"
    assert sorted(p.name for p in tmp.iterdir()) == ["precious"]


# --------------------------------------------------------------------------- real processes
SUBPROCESS_CASES = ["malformed TOML", "unknown key, nested", "zero period", "leader unreachable (custom matrix)",
                    "leader speed CSV, non-monotonic time", "--set through a number", "unknown built-in",
                    "unknown option"]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}
    env["COLUMNS"] = "80"
    return subprocess.run([sys.executable, "-m", "platoonlab.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=60)


@pytest.mark.parametrize("name", SUBPROCESS_CASES)
def test_subprocess_one_line_no_traceback(name: str, tmp: Path):
    case = CASES[name](tmp)
    out = tmp / "runs" / "out"
    proc = _cli("run", case.target, "--out", str(out), "--no-report", *short(case), *case.args, cwd=tmp)
    assert_one_error_line(proc.returncode, proc.stdout, proc.stderr, case.expect)
    assert proc.stdout == ""
    assert_no_run_folder(out)


def test_subprocess_default_out_folder_not_created(tmp: Path):
    """Without --out the run would go to runs/NAME-TIMESTAMP; bad input must not create it."""
    path = scenario(tmp, put("network.period", 0.0))
    proc = _cli("run", str(path), cwd=tmp)
    assert_one_error_line(proc.returncode, proc.stdout, proc.stderr, [str(path), "network.period"])
    assert not (tmp / "runs").exists()
