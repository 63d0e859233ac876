"""The interactive figures: decimation for the page, the figure data against numpy and
against Plotly's own schema, the beacon-loss estimate against the configured channel, the
page with and without Plotly, and the bird's-eye animation (GIF, and MP4 with ffmpeg)."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from platoonlab.report import birdseye
from platoonlab.report import interactive as ix
from platoonlab.report.platoon_figures import build_figures, loss_estimate
from platoonlab.report.reduce import read_series
from platoonlab.run.render import write_report
from platoonlab.run.pipeline import run_scenario
from platoonlab.scenario.load import load

from .folders import write_folder

series = arrays(np.float64, st.integers(1, 5000), elements=st.floats(-1e6, 1e6, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(y=series, buckets=st.integers(1, 300))
def test_decimation_keeps_every_buckets_extremes_in_time_order(y, buckets):
    t = np.arange(y.size) * 0.01
    grid = ix.PageGrid(t, buckets)
    yy = grid.line(y)
    assert yy.shape == grid.x.shape and np.all(np.diff(grid.x) >= 0)
    if y.size <= 2 * buckets + 2:
        np.testing.assert_array_equal(yy, y)
        return
    assert yy.size <= 2 * buckets + 1 and yy[-1] == y[-1]
    size = -(-y.size // buckets)
    for b, start in enumerate(range(0, y.size, size)):
        block = y[start:start + size]
        pair = yy[2 * b:2 * b + 2]
        assert sorted(pair) == sorted([block.min(), block.max()])
        # in the order they occur
        assert pair[0] == block[min(block.argmin(), block.argmax())]
    assert yy.max() == y.max() and yy.min() == y.min()


@settings(max_examples=40, deadline=None)
@given(lo=series, buckets=st.integers(1, 200))
def test_decimated_bands_cover_the_band(lo, buckets):
    hi = lo + 1.0
    grid = ix.PageGrid(np.arange(lo.size, dtype=float), buckets)
    dlo, dhi = grid.band(lo, hi)
    assert dlo.min() == lo.min() and dhi.max() == hi.max()
    if grid.size is not None:  # each bucket's held values cover all of its samples
        for b, start in enumerate(range(0, lo.size, grid.size)):
            assert dlo[2 * b] <= lo[start:start + grid.size].min() and dhi[2 * b] >= hi[start:start + grid.size].max()


@settings(max_examples=100, deadline=None)
@given(a=arrays(np.float64, st.integers(1, 50), elements=st.floats(-1e9, 1e9, allow_nan=False)))
def test_page_numbers_keep_four_digits_of_the_series_scale(a):
    out = ix.numbers(a)
    top = np.abs(a).max()
    if top == 0:
        assert all(v == 0 for v in out)
        return
    step = 10.0 ** (np.floor(np.log10(top)) - 3)
    np.testing.assert_allclose(np.array(out, dtype=float), a, rtol=0, atol=0.5 * step * (1 + 1e-9))
    assert ix.numbers([np.nan, np.inf, -np.inf, 1.0]) == [None, None, None, 1.0]


def test_bands_in_the_page_are_numpy_percentiles_over_runs(tmp_path):
    folder = write_folder(tmp_path / "f", runs=2, steps=400, n=3)  # short: not decimated; two runs: exact
    figures = {f["name"]: f for f in build_figures(folder.path, *read_series(folder.path))}
    spacing = figures["spacing_errors"]
    np.testing.assert_allclose(spacing["x"], folder.time, atol=1e-9)
    by_name = {}
    for trace in spacing["data"]:
        by_name.setdefault(trace["name"], []).append(trace)
    data = folder.vehicle["spacing_error"]  # (B, R, N)
    for v in (1, 2):
        lower, upper = by_name[f"vehicle {v} 5th–95th"]
        (median,) = by_name[f"vehicle {v}"]
        for trace, q in ((lower, 5), (upper, 95), (median, 50)):
            expected = np.percentile(data[:, :, v], q, axis=0)
            # rounded to 4 digits of the trace's largest magnitude: half a step of 1e-3 of it at most
            np.testing.assert_allclose(trace["y"], expected, rtol=0, atol=5e-4 * np.abs(expected).max() * (1 + 1e-9))
    assert not any(t["name"] == "leader" for t in spacing["data"])  # the leader has no spacing error
    speeds = figures["speeds"]
    assert sum(t["name"] == "run 0" and t.get("visible") == "legendonly" for t in speeds["data"]) == 3


def test_every_figure_is_valid_for_plotly(tmp_path):
    go = pytest.importorskip("plotly.graph_objects")
    folder = write_folder(tmp_path / "f", runs=3, steps=3000, n=4)  # long: decimated
    (folder.path / "metrics.json").write_text(json.dumps(
        {"settling_band": 0.1, "runs": 3, "per_run": {"spacing_error_max": [0.5, 0.7, None], "min_gap": [4, 4.5, 3]}}))
    figures = build_figures(folder.path, *read_series(folder.path))
    names = [f["name"] for f in figures]
    assert names == ["positions", "spacing_errors", "speeds", "accelerations", "information_age", "link_statistics", "gains",
                     "metric_distributions"]
    for fig in figures:
        go.Figure(ix.materialize(fig))  # raises on any property Plotly does not know or a wrong value
        for trace in fig["data"]:
            if trace.get("xshared"):
                assert len(trace["y"]) == len(fig["x"]) <= 2 * ix.PAGE_BUCKETS + 1
    hist = [t for t in figures[-1]["data"] if t["type"] == "histogram"]
    assert sorted(h["name"] for h in hist) == ["min gap", "spacing error max"]
    assert sorted(next(h for h in hist if h["name"] == "spacing error max")["x"]) == [0.5, 0.7]


def test_beacon_losses_estimated_from_the_age_match_the_channel(tmp_path):
    duration = 20.0
    lossy, _ = run_scenario(load("lpf-trapezoid-bernoulli", [f"simulation.duration={duration}", "runs=2"]),
                            tmp_path / "b", report=False)
    clean, _ = run_scenario(load("lpf-trapezoid", [f"simulation.duration={duration}"]), tmp_path / "c", report=False)
    p = 0.1666667  # the scenario's Bernoulli loss probability
    for folder, expected in ((lossy, p), (clean, 0.0)):
        manifest = json.loads((folder / "manifest.json").read_text())
        vehicles, links = read_series(folder)
        losses = loss_estimate(links, folder, manifest)
        beacons = links.n_runs * duration / 0.1  # per link: 10 Hz beacons
        sigma = np.sqrt(max(expected * (1 - expected), 1e-12) / beacons)
        # binomial spread per link, plus one beacon per run at the ends of the run
        assert np.all(np.abs(losses - expected) <= 4 * sigma + links.n_runs / beacons), (losses, expected)
    prescribed, _ = run_scenario(load("lpf-trapezoid-prescribed", ["simulation.duration=5"]), tmp_path / "p",
                                 report=False)
    assert loss_estimate(read_series(prescribed)[1], prescribed,
                         json.loads((prescribed / "manifest.json").read_text())) is None  # no beacons


def test_without_plotly_the_page_shows_the_pngs_and_the_pip_command(tmp_path, monkeypatch):
    import platoonlab.run.render as render

    folder, _ = run_scenario(load("lpf-trapezoid", ["simulation.duration=3"]), tmp_path / "run", report=False)
    monkeypatch.setattr(render, "plotly_available", lambda: False)
    page = write_report(folder).read_text()
    assert "-m pip install" in page and "[report]" in page
    assert "plotly.min.js" not in page, page[page.find("plotly.min.js") - 300:page.find("plotly.min.js") + 60]
    assert 'class="plotly-figure"' not in page
    for name in ("spacing_errors", "speeds", "accelerations", "information_age", "gains"):
        assert f'<img src="plots/{name}.png"' in page
    assert not (folder / "report_assets").exists()
    if ix.plotly_available():
        monkeypatch.undo()
        page = write_report(folder).read_text()
        assert page.count('class="plotly-figure"') == 7 and '<script src="report_assets/plotly.min.js"' in page
        assert (folder / "report_assets" / "plotly.min.js").stat().st_size > 1_000_000


def test_animation_frames_are_bounded_and_cover_the_run():
    t = np.arange(10001) * 0.01
    frames = birdseye.frame_indices(t.size, t)
    assert frames.size == birdseye.MAX_FRAMES and frames[0] == 0 and frames[-1] == t.size - 1
    short = np.arange(201) * 0.01  # 2 s: one frame per FRAME_PERIOD
    assert birdseye.frame_indices(short.size, short).size == 21


def test_animation_is_a_gif_without_ffmpeg_and_an_mp4_with_it(tmp_path, monkeypatch):
    from PIL import Image

    folder, _ = run_scenario(load("resilient-falsification-v4-lpf", ["simulation.duration=4"]), tmp_path / "run",
                             report=False)
    vehicles, links = read_series(folder)
    (folder / "plots").mkdir(exist_ok=True)
    expected = birdseye.frame_indices(vehicles.times.size, vehicles.times).size
    real_which = shutil.which
    monkeypatch.setattr(birdseye.shutil, "which", lambda name: None)
    (gif,) = birdseye.write_animation(folder, vehicles, links, "t")
    assert gif.name == "animation.gif"
    with Image.open(gif) as image:
        assert image.n_frames == expected and image.size == (640, 208)
    monkeypatch.setattr(birdseye.shutil, "which", real_which)
    if real_which("ffmpeg") is None or real_which("ffprobe") is None:
        pytest.skip("no ffmpeg on PATH: the MP4 path is not exercised here")
    (mp4,) = birdseye.write_animation(folder, vehicles, links, "t")
    assert mp4.name == "animation.mp4" and not gif.exists()  # one animation: the other format's is removed
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                            "stream=nb_read_frames,codec_name,width,height", "-of", "json", str(mp4)],
                           capture_output=True, text=True, check=True)
    stream = json.loads(probe.stdout)["streams"][0]
    assert (stream["codec_name"], int(stream["nb_read_frames"]), stream["width"], stream["height"]) == \
        ("h264", expected, 640, 208)


def test_the_birdseye_scene_holds_the_recorded_gaps_and_link_ages(tmp_path):
    """The scene the page plays, against the run's Parquet files read here: per frame the gap
    ahead of each follower (front of the one ahead minus its length, minus own front) and
    the style of each link's arc from its information age (fresh <= 1.5 beacon periods)."""
    import pyarrow.parquet as pq

    folder, _ = run_scenario(load("lpf-trapezoid-bernoulli", ["simulation.duration=6"]), tmp_path / "run")
    scene = json.loads((folder / "plots" / "animation.json").read_text())
    page = (folder / "report.html").read_text()
    assert '<canvas class="scene" id="scene-animation"' in page
    assert not list((folder / "plots").glob("animation.gif")) and not list((folder / "plots").glob("*.mp4"))

    ts = pq.read_table(folder / "timeseries.parquet", columns=["time", "vehicle", "position"]).to_pydict()
    n = 8
    position = np.asarray(ts["position"]).reshape(-1, n)  # rows are (time, vehicle)
    times = np.asarray(ts["time"]).reshape(-1, n)[:, 0]
    frames = np.searchsorted(times, np.asarray(scene["times"]) - 1e-9)
    assert np.allclose(times[frames], scene["times"], atol=1e-3)
    length = 4.0  # the seed platoon's vehicle length [m]
    expected_gap = position[frames, :-1] - length - position[frames, 1:]
    gaps = next(layer for layer in scene["layers"] if "fill" in layer and isinstance(layer["fill"], dict))
    assert np.allclose(np.asarray(gaps["rects"]["w"]), expected_gap, atol=0.011)

    links = pq.read_table(folder / "links.parquet", columns=["time", "receiver", "sender", "age"]).to_pydict()
    arcs = next(layer["arcs"] for layer in scene["layers"] if "arcs" in layer)
    style = np.asarray(arcs["style"])
    ages = np.asarray(links["age"]).reshape(times.size, -1)[frames]
    assert style.shape == ages.shape
    assert np.array_equal(style == 0, ages <= 0.15)  # green: fresh
    assert (style == 2).any() or (ages <= 0.5).all()  # lost beacons (p = 1/6) make some arcs grey
