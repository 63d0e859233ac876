"""The faults the property test (tests/property/) found, each kept here as the command line
that showed it: now exit 2 with one line that names the field and the reason (or exit 0
with meaningful results), never an internal error."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from tests.property.checks import result_faults

runner = CliRunner()

#: name -> (argv (given --out), exit code, what stderr's one line must hold)
CORPUS = {
    # property case 23: IndexError in the DMPC's assumed trajectories (23) older than their
    # horizon (delays beyond Assumption 4: run, as the beacon mode always did, with stale links)
    "a DMPC sweep over horizons shorter than the paper's delays": (
        ["sweep", "dmpc-paper", "--set", "simulation.duration=2.0", "--vary", "controller.horizon=2,3,4", "--runs",
         "2", "--jobs", "1"], 0, []),
    "a DMPC horizon shorter than the paper's delays": (
        ["run", "dmpc-paper", "--set", "controller.horizon=2", "--set", "simulation.duration=4", "--no-report"], 0, []),
    "a DMPC horizon shorter than an injected delay": (
        ["run", "dmpc-beacons-falsification", "--set", "controller.horizon=2", "--set", "simulation.duration=4",
         "--set", 'attacks=[{type="delay-injection", targets=[2,3], extra=2.0, start=1.0}]', "--no-report"], 0, []),
    # property case 1962: an engine lag of 1.8e308 s overflowed into NaN states; exit 0 with no metric
    "an engine lag beyond any drive train": (
        ["run", "resilient-falsification-v4-br", "--set", "platoon.lag=1.7976931348623157e+308", "--no-report"], 2,
        ["platoon.lag", "is no engine lag"]),
    "one vehicle's engine lag beyond any drive train": (
        ["run", "dmpc-paper", "--set", "platoon.lag=[0.5, 0.5, 0.6, 0.4, 0.2, 1e200]", "--no-report"], 2,
        ["platoon.lag", "1e+200 s is no engine lag"]),
    # property case 32 (manoeuvre kind): a record period of 2**63 s overflowed the recorded
    # times' array: OverflowError, exit 1
    "a manoeuvre's record period beyond any number of steps": (
        ["run", "split", "--set", "simulation.record_period=9223372036854775808", "--set", "runs=1", "--no-report"],
        2, ["simulation.record_period", "not a usable number of steps"]),
    "a manoeuvre's record period longer than its run": (
        ["run", "split", "--set", "simulation.record_period=100.0", "--set", "runs=1", "--no-report"],
        2, ["simulation.record_period", "longer than the run"]),
}


@pytest.mark.parametrize("name", list(CORPUS))
def test_a_case_the_property_test_found(name: str, tmp_path: Path):
    argv, code, expect = CORPUS[name]
    out = tmp_path / "out"
    result = runner.invoke(app, [*argv, "--out", str(out)])
    assert result.exit_code == code, (result.exit_code, result.output)
    if code == 2:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
        assert all(part in lines[0] for part in expect), lines[0]
        assert list(tmp_path.iterdir()) == []
    else:
        assert not result_faults(argv[0], "platoon", out, argv)
