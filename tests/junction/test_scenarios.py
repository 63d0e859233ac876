"""Junction scenarios end to end: built-ins, the run folder, bad input."""

import json

import numpy as np
import pyarrow.parquet as pq
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.junction.run import execute_junction
from platoonlab.scenario.load import load

runner = CliRunner()


def test_seed_junction_runs_to_a_report_with_an_animation(tmp_path):
    out = tmp_path / "seed"
    result = runner.invoke(app, ["run", "junction-seed-5g", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("scenario.toml", "manifest.json", "metrics.json", "timeseries.parquet", "report.html",
                 "plots/animation.json", "plots/figures.json"):
        assert (out / name).is_file(), name
    assert not list((out / "plots").glob("*.png"))  # the page draws every figure; PNGs with --static
    metrics = json.loads((out / "metrics.json").read_text())["overall"]
    assert metrics["conflicts"] == 0 and metrics["conflicts_baseline"] > 0
    # The occupancy timelines: one bar per vehicle from its first recorded instant inside the
    # conflicting area to the first outside (within a record period, 0.05 s, of the exact
    # times the simulation found), hatched only where conflicting vehicles overlap: never
    # with coordination, somewhere without it.
    figures = {f["name"]: f for f in json.loads((out / "plots" / "figures.json").read_text())["figures"]}
    (bars,) = figures["occupancy"]["data"]
    exact = json.loads((out / "metrics.json").read_text())["occupancy_run0"]
    assert len(bars["base"]) == len(exact) == 3
    for start, width, v in zip(bars["base"], bars["x"], exact):
        assert 0 <= start - v["ca_entry"] <= 0.05 + 1e-9 and 0 <= start + width - v["ca_exit"] <= 0.05 + 1e-9
    assert set(bars["marker"]["pattern"]["shape"]) == {""}
    assert "/" in figures["occupancy_baseline"]["data"][0]["marker"]["pattern"]["shape"]
    table = pq.read_table(out / "timeseries.parquet").to_pydict()
    assert set(table["route"]) == {"S-straight", "W-straight", "N-left"}
    page = (out / "report.html").read_text()
    assert '<canvas class="scene" id="scene-animation"' in page and "animation.gif" not in page  # no video unasked
    scene = json.loads((out / "plots" / "animation.json").read_text())
    # the three vehicles, one oriented rectangle (4 corners) each per frame, from before the
    # cooperation zone to after the last exit
    assert np.shape(scene["layers"][0]["polygons"]) == (len(scene["times"]), 3, 8)
    assert scene["times"][0] < 5 and scene["times"][-1] > 20

    # --static: the PNG of every figure and the same frames as a video, linked from the page
    result = runner.invoke(app, ["report", str(out), "--static"])
    assert result.exit_code == 0, result.output
    for name in ("plots/distance_to_ca.png", "plots/speeds.png", "plots/occupancy.png", "plots/occupancy_baseline.png"):
        assert (out / name).is_file(), name
    videos = [p for p in (out / "plots").glob("animation.*") if p.suffix in (".gif", ".mp4")]
    assert len(videos) == 1
    if videos[0].suffix == ".gif":
        from PIL import Image

        with Image.open(videos[0]) as gif:
            assert gif.n_frames == len(scene["times"])
    assert f'href="plots/{videos[0].name}"' in (out / "report.html").read_text()


def test_random_arrivals_monte_carlo_without_conflicts():
    out = execute_junction(load("junction-random", ["runs=5", "simulation.duration=70"]))
    m = out.metrics["overall"]
    assert m["cleared"] == 5 * 16 and m["conflicts"] == 0 and m["min_crossing_gap"] > 0
    assert m["conflicts_baseline"] > 0
    # Each run drew its own arrivals.
    first = [v.route.name for v in out.results[0].vehicles]
    assert any([v.route.name for v in r.vehicles] != first for r in out.results[1:])


def test_uncoordinated_baseline_scenario_shows_conflicts():
    out = execute_junction(load("junction-seed-uncoordinated"))
    assert out.metrics["overall"]["conflicts"] == 3  # all three pairs conflict and overlap


def test_validate_and_bad_input(tmp_path):
    assert runner.invoke(app, ["validate", "junction-random"]).exit_code == 0
    bad = runner.invoke(app, ["validate", "junction-seed-5g", "--set", "junction.cz_radius=400"])
    assert bad.exit_code == 2 and "junction" in bad.output and "cz_radius" in bad.output
    bad = runner.invoke(app, ["validate", "junction-seed-5g", "--set", "control.alpha=1.5"])
    assert bad.exit_code == 2 and "control.alpha" in bad.output
    out = tmp_path / "x"
    bad = runner.invoke(app, ["run", "junction-seed-5g", "--set", "vehicles.0.arm=Q", "--out", str(out)])
    assert bad.exit_code == 2 and "vehicles[0].arm" in bad.output and not out.exists()


def test_same_seed_same_numbers():
    a = execute_junction(load("junction-random", ["runs=2", "simulation.duration=30", "baseline=false"]))
    b = execute_junction(load("junction-random", ["runs=2", "simulation.duration=30", "baseline=false"]))
    for ra, rb in zip(a.results, b.results):
        np.testing.assert_array_equal(ra.s, rb.s)


def test_a_falsified_position_makes_the_virtual_platoon_collide():
    # Vehicle 1 claims to be 30 m further from the CA than it is: the vehicle behind it in
    # the virtual platoon closes up on a slot that is not there.
    clean = execute_junction(load("junction-seed-5g", ["baseline=false", "animation=false"]))
    lied = execute_junction(load("junction-seed-5g", ["baseline=false", "animation=false",
                                                     'attacks=[{type="falsification", targets=[1], start=5.0, '
                                                     'offset=-30.0}]']))
    assert clean.metrics["overall"]["conflicts"] == 0
    assert lied.metrics["overall"]["conflicts"] >= 1 and lied.metrics["overall"]["min_crossing_gap"] < 0
