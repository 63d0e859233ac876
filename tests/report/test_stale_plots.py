"""`report` without --static over a folder an earlier --static drew: the PNGs of the figures
the page now draws itself are removed (they would be linked beside data they may no longer
show), the files platoonlab did not write are kept, and nothing on the page points to a
missing file."""

from __future__ import annotations

import json
import re

import pytest

from platoonlab.run.render import PLOTS_INDEX, write_report
from platoonlab.run.pipeline import run_scenario
from platoonlab.scenario.load import load

pytest.importorskip("plotly", reason="the page draws the figures itself only with plotly (the [report] extra)")


def _linked(page: str) -> set[str]:
    return set(re.findall(r'(?:src|href)="(plots/[^"]+)"', page))


@pytest.mark.parametrize("legacy", [False, True], ids=["indexed", "folder-without-index"])
def test_report_after_static_removes_only_the_pngs_platoonlab_drew(tmp_path, legacy):
    folder, _ = run_scenario(load("lpf-trapezoid", ["simulation.duration=5"]), tmp_path / "run", report=False)
    write_report(folder, static=True)
    plots = folder / "plots"
    page_figures = [f["png"] for f in json.loads((plots / "figures.json").read_text())["figures"] if f.get("png")]
    assert page_figures and all((folder / p).is_file() for p in page_figures)  # --static drew their PNGs
    (plots / "mine.txt").write_text("my notes")
    if legacy:  # as a folder written before platoonlab kept plots/.platoonlab
        (plots / PLOTS_INDEX).unlink()

    page = write_report(folder).read_text()
    assert not any((folder / p).exists() for p in page_figures)
    assert (plots / "mine.txt").read_text() == "my notes"
    assert all((folder / p).is_file() for p in _linked(page)), _linked(page) - {
        p for p in _linked(page) if (folder / p).is_file()}
    index = set(json.loads((plots / PLOTS_INDEX).read_text()))
    assert "figures.json" in index and "mine.txt" not in index
    assert {p.name for p in plots.iterdir()} - {"mine.txt", PLOTS_INDEX} == index  # every other file is its own

    page = write_report(folder, static=True).read_text()  # and --static again draws them back
    assert all((folder / p).is_file() for p in page_figures)
    assert set(page_figures) <= _linked(page)
