"""DMPC scenarios end to end: built-ins, the run folder, bad input."""

import json

import numpy as np
import pyarrow.parquet as pq
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.control.dmpc.model import DmpcVehicle
from platoonlab.control.dmpc.terminal import largest_epsilon, terminal_ingredients
from platoonlab.dmpc.build import setup_of
from platoonlab.dmpc.run import execute_dmpc
from platoonlab.scenario.load import load

runner = CliRunner()
PLOTS = ("positions", "speeds", "accelerations", "jerks", "inputs", "delays")


def one_error_line(result) -> str:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output
    return lines[0]


def test_run_dmpc_paper_writes_the_folder(tmp_path):
    out = tmp_path / "paper"
    result = runner.invoke(app, ["run", "dmpc-paper", "--set", "simulation.duration=5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "converged: position" in result.stdout
    for name in ("scenario.toml", "manifest.json", "metrics.json", "timeseries.parquet", "report.html",
                 *(f"plots/{p}.png" for p in PLOTS)):
        assert (out / name).is_file(), name
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "dmpc" and manifest["steps"] == 50 and manifest["delays"] == "sequence"
    m = json.loads((out / "metrics.json").read_text())
    assert 3.0 <= m["convergence_time"]["position"] <= 4.5
    assert m["solves"] == 15 and sum(m["fallbacks"].values()) == 0 and m["cost_increases"] == 0
    assert m["solve_time_median"] > 0 and m["solve_time_p99"] >= m["solve_time_median"]
    assert max(m["constraint_violation_max"].values()) < 1e-9
    assert [r["n_k"] for r in m["rounds_detail"]][:4] == [13, 10, 17, 11]
    table = pq.read_table(out / "timeseries.parquet").to_pydict()
    assert len(table["time"]) == 51 * 6
    errors = np.array(table["position_error"]).reshape(51, 6)
    assert errors[0, 1:].tolist() == [2.0, 2.0, 2.0, -2.0, 0.0]  # the paper's initial states
    page = (out / "report.html").read_text()
    assert all(f'src="plots/{p}.png"' in page for p in PLOTS)


def test_list_and_validate_handle_the_dmpc_kind():
    listed = runner.invoke(app, ["list"]).stdout
    assert "dmpc-paper" in listed and "dmpc-turtlebot" in listed
    for name in ("dmpc-paper", "dmpc-turtlebot"):
        assert runner.invoke(app, ["validate", name]).exit_code == 0


def test_delays_above_the_bound_are_refused_naming_the_field(tmp_path):
    bad = runner.invoke(app, ["validate", "dmpc-paper", "--set", "delays.values=[1.0, 2.5]"])
    line = one_error_line(bad)
    assert "builtin:dmpc-paper" in line and "delays.values[1]" in line and "(N - 1) T" in line
    out = tmp_path / "x"
    bad = runner.invoke(app, ["run", "dmpc-paper", "--set", "horizon=10", "--out", str(out)])  # 1.3 s > 0.9 s
    assert "delays.values[0]" in one_error_line(bad) and not out.exists()
    bad = runner.invoke(app, ["validate", "dmpc-turtlebot", "--set", "delays.latency.high=0.9"])
    assert "delays.latency.high" in one_error_line(bad)


def test_other_bad_input_is_one_line_naming_the_field():
    cases = {"weights.Z=1": "weights.Z", "eps=50.0": "eps", "topology.neighbours=[[], [7], [2], [3], [4]]":
             "topology.neighbours", "plant.type=rk9": "plant.type", "delays.type=radio": "delays.type",
             "vehicles.0.varsigma=0.05": "vehicles[0].varsigma", "leader.speed=9.0": "leader.speed"}
    for override, field in cases.items():
        line = one_error_line(runner.invoke(app, ["validate", "dmpc-paper", "--set", override]))
        assert field in line, (override, line)


def test_eps_auto_is_the_largest_radius_of_lemma_1():
    sc = load("dmpc-paper", ["eps=auto", "bounds.jerk_per_step=false"]).scenario
    setup = setup_of(sc)
    A, B = DmpcVehicle(0.6).discrete(0.1)
    term = terminal_ingredients(A, B, 4 * np.eye(3), np.array([[0.1]]))
    expected = largest_epsilon(term, A, B, 0.1, {"speed": (-5.0, 3.0), "accel": (-6.0, 6.0), "input": (-25.0, 25.0),
                                                 "jerk": (-3.0, 3.0)})
    assert setup.eps[1] == expected and setup.eps[1] > 0.3  # follower 2, varsigma 0.6


def test_the_turtlebot_scenario_respects_the_speed_limit():
    out = execute_dmpc(load("dmpc-turtlebot"))
    v = out.run.states[:, 1:, 1]
    assert v.max() <= 0.22 + 1e-9 and v.min() >= -1e-9
    assert v.max() > 0.15  # the robots do catch up near the limit
    m = out.metrics
    # N = 5 cannot reach the terminal set from the initial spacing errors (Assumption 5 fails):
    # the relaxed Problem 1 (constraints kept) is used at first, then the DMPC and the terminal law.
    assert m["fallbacks"]["relaxed_terminal"] > 0 and m["fallbacks"]["terminal_law"] == 0
    assert m["final_error_max"]["position"] < 1e-6 and m["delay_steps_max"] >= 1
    assert max(m["constraint_violation_max"].values()) < 1e-9
