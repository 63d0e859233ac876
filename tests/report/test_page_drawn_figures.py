"""The figures that were matplotlib PNGs on every page and that the page now draws itself
(the DMPC's Yan 2020 figures, the junction's occupancy and detection, PDR(d), the ROC): valid for Plotly,
PNGs only when asked or without Plotly, and a page whose figures are all drawn by the
browser never imports matplotlib (~0.3 s of CPU per report)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from platoonlab.report import interactive as ix
from platoonlab.run.pipeline import run_scenario
from platoonlab.run.render import write_report
from platoonlab.scenario.load import load

CASES = {"dmpc": ("dmpc-paper", ["simulation.duration=5"]),
         "junction": ("junction-falsification-v1", ["runs=1", "simulation.duration=20", "animation=false"]),
         "platoon": ("lpf-trapezoid", ["simulation.duration=5"]),
         "radio": ("cacc-sinusoid-80211p", ["simulation.duration=5"]),
         "detection": ("resilient-falsification-v4-br", ["simulation.duration=80"])}  # the lie starts at 70 s
PAGE_DRAWN = {"dmpc": ["dmpc_positions", "dmpc_speeds", "dmpc_accelerations", "dmpc_jerks", "dmpc_inputs",
                       "dmpc_delays", "dmpc_modes"],
              "junction": ["occupancy", "occupancy_baseline", "detection"], "radio": ["pdr"],
              "detection": ["roc"]}


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("page-drawn")
    return {case: run_scenario(load(name, sets), root / case, report=False)[0] for case, (name, sets) in CASES.items()}


def test_a_page_whose_figures_the_browser_draws_never_imports_matplotlib(folders):
    if not ix.plotly_available():
        pytest.skip("without Plotly the page shows PNGs (matplotlib)")
    script = ("import sys\nfrom platoonlab.run.render import write_report\n"
              "for folder in sys.argv[1:]:\n    write_report(folder)\n"
              "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))")
    done = subprocess.run([sys.executable, "-c", script, *map(str, folders.values())], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "[]", done.stdout
    for case, folder in folders.items():
        assert not list((folder / "plots").glob("*.png")), case


@pytest.mark.parametrize("case", sorted(PAGE_DRAWN))
def test_the_figures_are_valid_for_plotly_and_pngs_come_when_asked(case, folders, monkeypatch):
    go = pytest.importorskip("plotly.graph_objects")
    folder = folders[case]
    write_report(folder)
    specs = {f["name"]: f for f in json.loads((folder / "plots" / "figures.json").read_text())["figures"]}
    assert set(PAGE_DRAWN[case]) <= set(specs)
    for name in PAGE_DRAWN[case]:
        go.Figure(ix.materialize(specs[name]))  # raises on any property Plotly does not know or a wrong value
        assert specs[name]["data"] and specs[name]["caption"] and specs[name]["png"] == f"plots/{name}.png"
        assert not (folder / "plots" / f"{name}.png").exists()
    write_report(folder, static=True)
    page = (folder / "report.html").read_text()
    for name in PAGE_DRAWN[case]:  # drawn by the page, its PNG linked
        assert (folder / "plots" / f"{name}.png").stat().st_size > 5_000 and f'href="plots/{name}.png"' in page
    import platoonlab.run.render as render

    monkeypatch.setattr(render, "plotly_available", lambda: False)
    page = write_report(folder).read_text()  # without Plotly: the PNGs, shown
    for name in PAGE_DRAWN[case]:
        assert f'<img src="plots/{name}.png"' in page


def test_the_roc_figure_holds_the_detection_metrics(folders):
    folder = folders["detection"]
    write_report(folder)
    roc = json.loads((folder / "metrics.json").read_text())["detection"]["roc"]
    (figure,) = [f for f in json.loads((folder / "plots" / "figures.json").read_text())["figures"] if f["name"] == "roc"]
    curve = figure["data"][0]
    assert curve["x"] == ix.numbers(roc["false_alarm_rate"]) and curve["y"] == ix.numbers(roc["detection_rate"])
    assert curve["customdata"] == ix.numbers(roc["delta"]) and max(curve["y"]) == 1.0  # the liar is caught at some delta


def test_the_written_out_colour_scales_are_matplotlibs():
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    from platoonlab.report.scene import SCALES, scale_colours

    for name, table in SCALES.items():
        assert table == [to_hex(colormaps[name](i / 10)) for i in range(11)]
        assert scale_colours(name) == table
    assert scale_colours("viridis", 3) == [to_hex(colormaps["viridis"](x)) for x in (0.0, 0.5, 1.0)]
    for n in (11, 50, 64, 257):  # beyond ten vehicles: viridis from its written-out table, as the PNGs draw it
        assert ix.colours(n) == [to_hex(colormaps["viridis"](i / (n - 1))) for i in range(n)]
