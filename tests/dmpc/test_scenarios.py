"""DMPC built-ins end to end (metrics, run folder, plots) and bad input."""

import importlib.util

import numpy as np
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.control.dmpc.model import DmpcVehicle
from platoonlab.control.dmpc.terminal import largest_epsilon, terminal_ingredients
from platoonlab.core.errors import InputError
from platoonlab.report.dmpc_plots import CAPTIONS, write_dmpc_plots
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
from tests.dmpc.helpers import errors, run

runner = CliRunner()


def one_error_line(result) -> str:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output
    return lines[0]


@pytest.fixture(scope="module")
def paper():
    return run("dmpc-paper")


def test_dmpc_paper_keeps_the_results_of_section_5_1(paper):
    output, res, _ = paper
    m = output.model.controller.extra_metrics(res)
    # Paper: positions ~3.6 s, speeds ~3.8 s (tolerance 5 cm, cm/s here).
    assert 3.0 <= m["convergence_time"]["position"] <= 4.5 and 3.0 <= m["convergence_time"]["speed"] <= 4.5
    assert m["solves"] == 15 and sum(m["fallbacks"].values()) == 0 and m["cost_increases"] == 0
    assert m["stale_links"] == 0 and m["delay_steps_max"] == 19  # (34)'s 1.9 s
    assert max(m["constraint_violation_max"].values()) < 1e-9
    assert m["initial_error_max"] == {"position": 2.0, "speed": 3.0, "acceleration": 2.0}  # the paper's start
    assert m["final_error_max"]["position"] < 1e-6 and m["eps"] == [0.3] * 5
    assert m["solve_time_median"] > 0 and m["solve_time_p99"] >= m["solve_time_median"]


def test_the_run_folder_gives_the_papers_figures_and_metrics(paper, tmp_path):
    import json

    import pyarrow.parquet as pq

    from platoonlab.report.interactive import materialize, numbers
    from platoonlab.run.pipeline import run_scenario
    from platoonlab.run.render import write_report

    folder, _ = run_scenario(load("dmpc-paper"), tmp_path / "paper")
    metrics = json.loads((folder / "metrics.json").read_text())["controller"]
    assert metrics["solves"] == 15 and metrics["cost_increases"] == 0
    assert {"dmpc_mode", "dmpc_rounds"} <= set(pq.read_schema(folder / "timeseries.parquet").names)
    # The page draws the paper's figures (no PNG unless asked), in the order of CAPTIONS.
    specs = [f for f in json.loads((folder / "plots" / "figures.json").read_text())["figures"]
             if f["name"].startswith("dmpc_")]
    assert [f"{f['name']}.png" for f in specs] == list(CAPTIONS)
    assert not any((folder / "plots" / name).exists() for name in CAPTIONS)
    page = (folder / "report.html").read_text()
    assert all(f'id="fig-{f["name"]}"' in page for f in specs)
    # Fig. 2 (b), the tracking errors, holds the simulated errors (here from the model's states).
    traces = materialize(specs[0])["data"]
    panel_b = [tr for tr in traces if tr.get("xaxis") == "x2"]
    _, res, _ = paper
    e = errors(res)[..., 0]
    assert [tr["name"] for tr in panel_b] == [f"F{i}" for i in range(1, 6)]
    for i, trace in enumerate(panel_b):
        assert trace["x"] == pytest.approx(res.time.tolist(), abs=1e-6)
        np.testing.assert_allclose(np.array(trace["y"], dtype=float), numbers(e[:, i]), atol=1e-12)
    # Fig. 5's bounds are the scenario's jerk bounds, dashed.
    jerk_bounds = sorted(sh["y0"] for sh in specs[3]["layout"]["shapes"] if sh["line"]["dash"] == "dash")
    assert jerk_bounds == sorted(load("dmpc-paper").scenario.controller.jerk)
    write_report(folder, static=True)  # PNGs when asked, from the files alone, linked by the page
    assert all((folder / "plots" / name).stat().st_size > 10_000 for name in CAPTIONS)
    page = (folder / "report.html").read_text()
    assert all(f"plots/{name}" in page for name in CAPTIONS)
    paths = write_dmpc_plots(folder)  # again, from the files alone
    assert sorted(p.name for p in paths) == sorted(CAPTIONS)


def test_the_turtlebot_scenario_respects_the_speed_limit():
    output, res, _ = run("dmpc-turtlebot")
    v = res.speed[:, 0, 1:]
    assert v.max() <= 0.22 + 1e-9 and v.min() >= -1e-9
    assert v.max() > 0.15  # the robots do catch up near the limit
    m = output.model.controller.extra_metrics(res)
    # N = 5 cannot reach the terminal set from the initial spacing errors (Assumption 5 fails):
    # the relaxed Problem 1 (constraints kept) is used at first, then the DMPC and the terminal law.
    assert m["fallbacks"]["relaxed_terminal"] > 0 and m["fallbacks"]["terminal_law"] == 0
    assert m["final_error_max"]["position"] < 1e-6 and m["delay_steps_max"] >= 1
    assert max(m["constraint_violation_max"].values()) < 1e-9 and m["cost_increases"] == 0
    assert np.abs(res.age).max() > 0.2  # the 5 Hz beacons were delayed and lost


def test_a_falsified_leader_position_reaches_the_followers_plans():
    output, res, rec = run("dmpc-beacons-falsification")
    e = errors(res)[..., 0]
    at = lambda t: np.searchsorted(res.time, t)  # noqa: E731
    assert np.abs(e[at(9.9)]).max() < 0.05  # settled before the attack
    # +2 m on the leader's beacons from 10 s to 15 s: the desired trajectory moves 2 m ahead.
    np.testing.assert_allclose(e[at(14.9)], 2.0, atol=0.05)
    assert np.abs(e[-1]).max() < 0.05  # back once the beacons tell the truth
    m = output.model.controller.extra_metrics(res)
    assert max(m["constraint_violation_max"].values()) < 1e-9
    assert np.abs(res.age).max() >= 0.2  # 10 % losses: some links went without news


def test_list_and_validate_handle_the_dmpc_built_ins():
    listed = runner.invoke(app, ["list"]).stdout
    for name in ("dmpc-paper", "dmpc-turtlebot", "dmpc-beacons-falsification"):
        assert name in listed and runner.invoke(app, ["validate", name]).exit_code == 0


@pytest.mark.parametrize("override, field", [
    ("controller.period=0.15", "controller.period"),
    ("controller.eps=50.0", "controller.eps"),
    ("controller.eps=[0.3, 0.3]", "controller.eps"),
    ("controller.weights.Z=1", "controller.weights.Z"),
    ("controller.solver=osqp", "controller.solver"),
    ("controller.speed=[0.0, 4.0]", "controller.speed"),
    ("controller.accel=[1.0, 6.0]", "controller.accel"),
    ("topology.type=pf", "topology"),
    ('spacing={ type = "constant-headway", standstill = 4.0, headway = 0.5 }', "spacing.type"),
    ("platoon.lag=0.05", "platoon.lag"),
    ("platoon.lag=[0.5, 0.5, 0.6, 0.4, 0.1, 0.8]", "platoon.lag[4]"),
    ("simulation.integrator=rk4", "simulation.integrator"),
    ('platoon.dynamics={ type = "nonlinear" }', "simulation.integrator"),
    ("controller.horizon=1", "controller.horizon"),
])
def test_bad_input_is_one_line_naming_the_field(override, field):
    line = one_error_line(runner.invoke(app, ["validate", "dmpc-paper", "--set", override]))
    assert "builtin:dmpc-paper" in line and field in line, line


def test_eps_auto_is_the_largest_radius_of_lemma_1():
    model = build_model(load("dmpc-paper", ["controller.eps=auto", "controller.jerk_per_step=false"]))
    A, B = DmpcVehicle(0.6).discrete(0.1)
    term = terminal_ingredients(A, B, 4 * np.eye(3), np.array([[0.1]]))
    expected = largest_epsilon(term, A, B, 0.1, {"speed": (-5.0, 3.0), "accel": (-6.0, 6.0), "input": (-25.0, 25.0),
                                                 "jerk": (-3.0, 3.0)})
    eps = model.controller.p.eps
    assert eps[2] == expected and eps[2] > 0.3  # follower 2, varsigma 0.6


def test_a_missing_solver_is_named_with_its_pip_command_before_any_work(monkeypatch, tmp_path):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "daqp" else real(name, *a))
    with pytest.raises(InputError) as err:
        build_model(load("dmpc-paper"))
    assert err.value.field == "controller.solver" and "-m pip install" in str(err.value) and "[mpc]" in str(err.value)
    out = tmp_path / "run"
    line = one_error_line(runner.invoke(app, ["run", "dmpc-paper", "--out", str(out)]))
    assert "daqp" in line and not out.exists()
