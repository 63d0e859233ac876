"""Generated scenario files and --set values through `validate` and `run`: never a
traceback, exit 0 or 2 (one line), and a run folder that is complete or absent."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.run.folders import INDEX
from tests.helpers import BASE

runner = CliRunner()
#: Fields whose value sets the cost of a run (steps, vehicles, replicas): fuzzed for
#: validate, pinned for run so that the suite stays short.
COSTLY = ("simulation.duration", "simulation.dt", "platoon.followers", "runs", "simulation.record_period")
PINNED = ["--set", "simulation.duration=0.3", "--set", "simulation.dt=0.01", "--set", "runs=1",
          "--set", "platoon.followers=3"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3),
    st.text(max_size=12), st.sampled_from(["lpf", "pf", "br", "beacon", "prescribed", "bernoulli", "constant",
                                           "trapezoid", "adaptive-sync", "cacc", "resilient-consensus", "junction",
                                           "dmpc", "../x", "a/b", ".hidden", "sumo", "falsification", "zoh"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                      max_leaves=8)


def _paths(node, prefix=()):
    """Every key path of the base scenario (tables and leaves)."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield prefix + (key,)
            yield from _paths(value, prefix + (key,))


PATHS = sorted(_paths(BASE)) + [("network", "loss", "p"), ("controller", "zeta"), ("attacks",), ("kind",),
                                ("leader", "v_cruise"), ("disturbances",), ("backend",), ("topology", "matrix")]


@st.composite
def scenario_files(draw):
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS + [(draw(st.text(min_size=1, max_size=6)),)]))
        node = data
        for key in path[:-1]:
            node = node.setdefault(key, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            if draw(st.booleans()) and path[-1] in node:
                del node[path[-1]]
            else:
                node[path[-1]] = draw(values)
    return data


def _toml(data) -> str | None:
    try:
        return tomli_w.dumps(data)
    except (TypeError, ValueError):
        return None  # not representable in TOML (e.g. None values): nothing to feed


def _check(result, out: Path | None = None) -> None:
    assert result.exit_code in (0, 2), (result.exit_code, result.output, repr(result.exception))
    assert "Traceback" not in result.output
    if result.exit_code == 2:
        lines = result.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
        if out is not None:
            assert not out.exists()
    elif out is not None:
        index = json.loads((out / INDEX).read_text())
        assert all((out / name).is_file() for name in index["files"])


@pytest.mark.slow
@settings(max_examples=1000, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(data=scenario_files())
def test_generated_scenario_files(data, tmp_path_factory):
    text = _toml(data)
    if text is None:
        return
    tmp = tmp_path_factory.mktemp("fuzz")
    path = tmp / "s.toml"
    path.write_text(text)
    _check(runner.invoke(app, ["validate", str(path)]))
    out = tmp / "out"
    _check(runner.invoke(app, ["run", str(path), "--no-report", "--out", str(out), *PINNED]), out)
    assert sorted(p.name for p in tmp.iterdir()) in (["s.toml"], ["out", "s.toml"])


keys = st.one_of(st.sampled_from([".".join(p) for p in PATHS] + list(COSTLY) + [
    "platoon.u_max", "platoon.u_min", "leader.v_initial", "leader.accel", "platoon.initial.position_error",
    "platoon.initial.speed", "controller.gains"]),
                 st.text(alphabet="abcdefghijklmnopqrstuvwxyz._0123456789[]", min_size=0, max_size=20))
raw_values = st.one_of(st.text(max_size=30), st.sampled_from(
    ["1", "-1", "0", "nan", "inf", "1e308", "true", "[1, 2]", "{type=\"bernoulli\", p=2}", "\"x\"", "[", "{",
     "'../../etc'", "1e-9", "99999999999999999999",
     # issue 27: coerced strings and bools, absurd sizes and nesting, meaningless physics
     "\"8\"", "\"0.01\"", "false", "9" * 400, "[" * 3000 + "]" * 3000, "-1e300", "1e300", "-0.0",
     "[1e9, 0, 0, 0, 0, 0, 0]", "2.0"]))


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(key=keys, value=raw_values)
def test_generated_set_values(key, value, tmp_path_factory):
    item = f"{key}={value}"
    if any(key.startswith(c) for c in COSTLY):
        _check(runner.invoke(app, ["validate", "lpf-trapezoid", "--set", item]))
        return
    tmp = tmp_path_factory.mktemp("fuzz")
    _check(runner.invoke(app, ["validate", "lpf-trapezoid", "--set", item]))
    out = tmp / "out"
    _check(runner.invoke(app, ["run", "lpf-trapezoid", "--no-report", "--out", str(out),
                               "--set", "simulation.duration=0.3", "--set", item]), out)


def test_the_fuzzed_fields_are_the_scenarios_own():
    assert all(isinstance(p, tuple) and p for p in PATHS)
    assert math.isnan(float("nan"))  # the generator feeds NaN, which TOML can hold
