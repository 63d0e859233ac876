"""The report of one built-in of every kind (a platoon, a DMPC platoon, an attacked Monte
Carlo platoon, a junction), opened in headless Chromium over the DevTools protocol: the
page loads with no console error, every figure drew (Plotly: its SVG holds trace marks;
images decoded, the bird's-eye animation played on its canvas), and every request stays inside the run folder. A
full-page screenshot of each is kept (path printed; see tests/report/browser.py)."""

from __future__ import annotations

import json

import pytest

from platoonlab.run.pipeline import run_scenario
from platoonlab.scenario.load import load

from .browser import Chromium, artifact_dir, chromium_binary, outside

pytestmark = pytest.mark.slow

CASES = {
    "platoon": ("lpf-trapezoid", ["simulation.duration=15"]),
    "dmpc": ("dmpc-paper", ["simulation.duration=5"]),
    "montecarlo": ("resilient-burst-lpf", ["simulation.duration=8", "runs=3"]),
    "junction": ("junction-seed-5g", ["simulation.duration=25"]),
}


@pytest.fixture(scope="module")
def browser():
    pytest.importorskip("websocket", reason="websocket-client (the [test] extra) drives Chromium")
    pytest.importorskip("plotly", reason="the interactive page needs plotly (the [report] extra)")
    if chromium_binary() is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    with Chromium() as chromium:
        yield chromium


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_report_draws_every_figure_offline_without_console_errors(case, browser, tmp_path):
    name, sets = CASES[case]
    folder, _ = run_scenario(load(name, sets), tmp_path / "run")
    shot = artifact_dir() / f"report-{case}.png"
    visit = browser.visit(folder / "report.html", screenshot=shot)
    print(f"\n{case}: screenshot {shot}; load {visit.load_ms:.0f} ms, figures drawn at {visit.drawn_ms} ms")

    assert visit.console_errors == []
    assert outside(visit, folder) == [], "requests leaving the run folder"
    assert any(u.endswith("/report_assets/plotly.min.js") for u in visit.requests)  # plotly.js from beside the page
    figures = visit.figures
    assert figures["interactive"] and figures["drawError"] is None and figures["drawn"] is not None
    specs = json.loads((folder / "plots" / "figures.json").read_text())["figures"]
    assert [p["id"] for p in figures["plots"]] == [f"fig-{s['name']}" for s in specs]
    for plot, spec in zip(figures["plots"], specs):
        assert plot["svg"] >= 1, plot
        assert plot["traces"] >= 1 and plot["marks"] >= 1, (plot, len(spec["data"]))  # something drawn, not an empty frame
    for image in figures["images"]:
        assert image["ok"], image
    for video in figures["videos"]:
        assert video["error"] is None and video["ready"] >= 1 and video["width"] > 0, video
    # every platoon and junction run has its bird's-eye view, played by the page: every frame
    # of the scene reached, and the canvas holds more than a background
    (scene,) = figures["scenes"]
    frames = len(json.loads((folder / "plots" / "animation.json").read_text())["times"])
    assert scene["drawn"] and scene["error"] is None and scene["frames"] == frames > 1, scene
    assert scene["inked"] >= 5, scene
    assert not [m for m in figures["images"] + figures["videos"] if "animation." in m["src"]]  # no video unasked
    assert figures["figures"] == (len(figures["plots"]) + len(figures["images"]) + len(figures["videos"])
                                  + len(figures["scenes"]))
    assert shot.is_file() and shot.stat().st_size > 10_000
