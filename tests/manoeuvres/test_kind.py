"""The manoeuvre kind end to end: a built-in's run folder (metrics.json, timeseries, the
bird's-eye PNG, the report), and bad scenario files refused in one line naming the file
and the field, exit 2, no folder left."""

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.scenario.load import library_names

runner = CliRunner()


def test_every_manoeuvre_builtin_is_in_the_library():
    from platoonlab.manoeuvres import ATTACK_NAMES, NAMES

    assert set(NAMES) | set(ATTACK_NAMES) <= set(library_names())


def test_a_split_run_folder(tmp_path):
    out = tmp_path / "split"
    result = runner.invoke(app, ["run", "split", "--set", "runs=2", "--set", "simulation.duration=12",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    (split,) = metrics["manoeuvres"]
    assert split["type"] == "split" and split["completed"] == 2 and metrics["collision_runs"] == 0
    table = pq.read_table(out / "timeseries.parquet")
    assert table.num_rows == 2 * 121 * 6  # runs x recorded instants (0.1 s over 12 s) x vehicles
    last = table.filter((table["run"].to_numpy() == 1) & (table["time"].to_numpy() > 11.95))
    assert last["lead"].to_pylist() == [0, 0, 0, 3, 3, 3]  # the split, as every vehicle knows it
    page = (out / "report.html").read_text()
    assert "Manoeuvres" in page and 'id="fig-manoeuvre-lanes"' in page  # the page draws the lane figure
    assert not (out / "plots" / "manoeuvre-lanes.png").exists()  # no PNG unless asked (--static)
    (figure,) = json.loads((out / "plots" / "figures.json").read_text())["figures"]
    run0 = table.filter(table["run"].to_numpy() == 0)
    n, instants = 6, 121
    position = run0["position"].to_numpy().reshape(instants, n)
    lateral = run0["y"].to_numpy().reshape(instants, n)
    lanes = 2
    assert len(figure["data"]) == (lanes + 1) * n and figure["x"] == [round(0.1 * k, 6) for k in range(instants)]
    for i in range(n):  # each instant in exactly one lane's panel, at the position relative to the leader
        panels = [figure["data"][p * n + i]["y"] for p in range(lanes)]
        assert all(sum(v is not None for v in at) == 1 for at in zip(*panels))
        shown = [next(v for v in at if v is not None) for at in zip(*panels)]
        relative = position[:, i] - position[:, 0]  # the page keeps 4 significant digits of each trace's largest
        assert shown == pytest.approx(relative, abs=1e-3 * abs(relative).max() + 1e-12)
        assert figure["data"][lanes * n + i]["y"] == pytest.approx(lateral[:, i], abs=1e-3 * abs(lateral[:, i]).max() + 1e-12)
    result = runner.invoke(app, ["report", str(out), "--static"])
    assert result.exit_code == 0, result.stderr
    png = (out / "plots" / "manoeuvre-lanes.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert 'href="plots/manoeuvre-lanes.png"' in (out / "report.html").read_text()  # linked beside the figure


SCENARIO = """schema_version = 1
kind = "manoeuvre"
name = "bad"
[simulation]
duration = 10.0
[platoon]
vehicles = 3
{others}
[[manoeuvres]]
type = "{type}"
at = {at}
vehicle = {vehicle}
"""


@pytest.mark.parametrize("fill, field", [
    (dict(type="leave", at=2.0, vehicle=7, others=""), "manoeuvres[0].vehicle"),
    (dict(type="leave", at=-1.0, vehicle=1, others=""), "manoeuvres[0].at"),
    (dict(type="u-turn", at=2.0, vehicle=1, others=""), "manoeuvres[0].type"),
    (dict(type="join-back", at=2.0, vehicle=1, others=""), "manoeuvres[0].vehicle"),  # already a member
    (dict(type="join-back", at=2.0, vehicle=3, others="[[others]]\nlane = 5\nposition = -50.0\nspeed = 20.0"),
     "others[0].lane"),
])
def test_bad_manoeuvre_scenarios_exit_2_naming_the_field(tmp_path, fill, field):
    path = tmp_path / "bad.toml"
    path.write_text(SCENARIO.format(**fill))
    out = tmp_path / "runs" / "out"
    result = runner.invoke(app, ["run", str(path), "--out", str(out)])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(path) in lines[0] and field in lines[0], lines
    assert not out.exists() and not (out.parent.exists() and list(out.parent.iterdir()))


def test_join_middle_needs_a_member_with_a_follower(tmp_path):
    path = tmp_path / "bad.toml"
    text = SCENARIO.format(type="join-middle", at=1.0, vehicle=3,
                           others="[[others]]\nlane = 1\nposition = -50.0\nspeed = 25.0")
    path.write_text(text + "behind = 2\n")  # vehicle 2 is the platoon's last
    result = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2 and "manoeuvres[0].behind" in result.stderr and "join-back" in result.stderr


@pytest.mark.parametrize("extra, tail, field", [
    ("", "lane = 5\n", "manoeuvres[0].lane"),  # lane-change off the road
    ("[[platoons]]\nvehicles = 2\nposition = -60.0\nspeed = 25.0\nlane = 3\n", "lane = 1\n", "platoons[0].lane"),
])
def test_bad_lane_changes_and_platoons_exit_2_naming_the_field(tmp_path, extra, tail, field):
    path = tmp_path / "bad.toml"
    path.write_text(SCENARIO.format(type="lane-change", at=1.0, vehicle=0, others=extra) + tail)
    out = tmp_path / "runs" / "out"
    result = runner.invoke(app, ["run", str(path), "--out", str(out)])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and field in lines[0], lines
    assert not out.exists()
