"""The bad inputs of issue 27, each once exit 0 with a meaningless result or exit 1: now
exit 2 with one line naming the file and the field, and the reason. No type is coerced
(pydantic strict: true is no count, "8" is no number); values no vehicle can mean are
refused; absurd sizes and nesting are input errors, not internal ones."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app

runner = CliRunner()

#: name -> (scenario, --set values, what the error line must hold)
CASES = {
    "followers=true": ("lpf-trapezoid", ["platoon.followers=true"], ["platoon.followers", "valid integer"]),
    "followers as a string": ("lpf-trapezoid", ['platoon.followers="8"'], ["platoon.followers", "valid integer"]),
    "dt as a string": ("lpf-trapezoid", ['simulation.dt="0.01"'], ["simulation.dt", "valid number"]),
    "runs as a float": ("lpf-trapezoid", ["runs=2.0"], ["runs", "valid integer"]),
    "a gain as a bool": ("lpf-trapezoid", ["controller.gains=[true, 4.0, 2.0]"], ["controller.gains", "number"]),
    "a negative u_max": ("lpf-trapezoid", ["platoon.u_max=-1"], ["platoon.u_max", "cannot accelerate"]),
    "a positive u_min": ("lpf-trapezoid", ["platoon.u_min=0.5"], ["platoon.u_min", "cannot brake"]),
    "an unreachable profile": ("lpf-trapezoid", ["platoon.u_max=0.5"], ["leader.accel", "cannot follow its profile"]),
    "an unreachable braking": ("cacc-braking-lossy", ["platoon.u_min=-2"], ["leader.decel", "cannot follow its profile"]),
    "a speed of 1e300": ("lpf-trapezoid", ["leader.v_initial=1e300"], ["leader.v_initial", "beyond any road vehicle"]),
    "a DMPC offset of 1e9 m": ("dmpc-paper", ["platoon.initial.position_error=[1e9, 2.0, 2.0, -2.0, 0.0]"],
                               ["platoon.initial.position_error", "not a platoon's start"]),
    "coincident junction vehicles": ("junction-seed-5g", ['vehicles.1.arm="S"'],
                                     ["vehicles[1].distance", "inside vehicles[0]", "arm S"]),
    "400 nines of runs": ("lpf-trapezoid", ["runs=" + "9" * 400], ["runs", "too large", "400 digits"]),
    "a huge horizon": ("dmpc-paper", ["controller.horizon=" + "9" * 30], ["controller.horizon", "too large"]),
    "a --set value nested 5000 deep": ("lpf-trapezoid", ["notes=" + "[" * 5000 + "]" * 5000],
                                       ["--set", "nested too deeply"]),
}


def one_error_line(result, expect: list[str]) -> str:
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for part in expect:
        assert part in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_meaningless_input_is_refused_with_its_reason(name: str, command: str, tmp_path: Path):
    scenario, values, expect = CASES[name]
    sets = [x for v in values for x in ("--set", v)]
    out = ["--out", str(tmp_path / "r"), "--no-report"] if command == "run" else []
    one_error_line(runner.invoke(app, [command, scenario, *sets, *out]), expect)
    assert list(tmp_path.iterdir()) == []


def test_a_file_nested_5000_deep_is_malformed_toml(tmp_path: Path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    one_error_line(runner.invoke(app, ["validate", str(path)]), [str(path), "nested too deeply"])


def test_an_integer_where_a_float_is_expected_is_no_coercion_and_stays_accepted():
    result = runner.invoke(app, ["validate", "lpf-trapezoid", "--set", "simulation.duration=10", "--set",
                                 "platoon.length=4", "--set", "leader.v_cruise=30"])
    assert result.exit_code == 0, result.output


def test_the_sweep_refuses_a_string_where_its_axis_needs_a_number(tmp_path: Path):
    result = runner.invoke(app, ["sweep", "lpf-trapezoid", "--vary", 'network.period="0.1","0.2"', "--out",
                                 str(tmp_path / "c")])
    one_error_line(result, ["network.period", "valid number"])
    assert list(tmp_path.iterdir()) == []
