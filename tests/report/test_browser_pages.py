"""Each kind's page (platoon, junction, DMPC, sweep, compare, manoeuvre) opened in headless Chromium:
the verdict is the first thing shown (the first element after the title and description,
above every section, figure and table, on the first screen), no figure is missing (images
decoded, Plotly figures drew marks) and every relative link names a file of the folder.
Skips without chromium (Debian: apt-get install chromium)."""

from __future__ import annotations

import pytest

from .browser import Chromium, artifact_dir, chromium_binary, missing_files, outside
from .pages import KINDS, build_page

pytestmark = pytest.mark.slow
SCREEN = (1200, 900)  # [px] the first screen


@pytest.fixture(scope="module")
def browser():
    pytest.importorskip("websocket", reason="websocket-client (the [test] extra) drives Chromium")
    if chromium_binary() is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    with Chromium(width=SCREEN[0], height=SCREEN[1]) as chromium:
        yield chromium


@pytest.mark.parametrize("kind", KINDS)
def test_the_verdict_comes_first_and_nothing_is_missing(kind, browser, tmp_path):
    folder = build_page(kind, tmp_path)
    shot = artifact_dir() / f"first-screen-{kind}.png"
    visit = browser.visit(folder / "report.html", screenshot=shot, full_page=False)
    layout, figures = visit.layout, visit.figures

    assert visit.console_errors == [] and visit.failed == []
    assert outside(visit, folder) == [], "requests leaving the folder"
    assert layout["first"] == "verdict", layout["first"]
    assert len(layout["verdict"]) > 40 and any(ch.isdigit() for ch in layout["verdict"]), layout["verdict"]
    assert layout["firstOther"] is not None and layout["verdictBottom"] <= layout["firstOther"]
    assert layout["verdictBottom"] < SCREEN[1]  # on the first screen, without scrolling
    assert missing_files(visit, folder) == []
    assert layout["refs"], "a page that links nothing"
    assert figures["images"] or figures["plots"], "no figure at all"
    for image in figures["images"]:
        assert image["ok"] and image["width"] > 0, image
    for plot in figures["plots"]:
        assert plot["svg"] >= 1 and plot["marks"] >= 1, plot
    assert figures["drawError"] is None
    assert shot.is_file() and shot.stat().st_size > 10_000
