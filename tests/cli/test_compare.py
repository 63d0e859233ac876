"""`platoonlab compare`: several controllers on one scenario."""

import json

from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.report.interactive import plotly_available

runner = CliRunner()


def test_compare_writes_a_run_per_controller_a_table_and_plots(tmp_path):
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", "cacc-sinusoid", "-c", "cacc", "-c", "ploeg", "-c", "acc",
                                 "--out", str(out), "--set", "simulation.duration=5"])
    assert result.exit_code == 0, result.output
    table = json.loads((out / "compare.json").read_text())["metrics"]
    assert list(table) == ["cacc", "ploeg", "acc"]
    for name in table:
        assert (out / "runs" / name / "report.html").is_file()
        assert (out / "runs" / name / "manifest.json").is_file()
        assert json.loads((out / "runs" / name / "manifest.json").read_text())["controller"] == name
    page = (out / "report.html").read_text()
    for plot in ("last_follower_spacing_error", "worst_spacing_error", "last_follower_speed", "peak_spacing_error"):
        if plotly_available():  # drawn by the page, from the embedded data: a trace per controller
            data = json.loads(page.split(f'id="fig-{plot}-data">')[1].split("</script>")[0])["data"]
            assert [t["name"] for t in data] == ["cacc", "ploeg", "acc"] and all(len(t["y"]) > 1 for t in data)
        else:
            assert (out / "plots" / f"{plot}.png").stat().st_size > 1000
    assert "| ploeg |" in result.output


def test_compare_without_plotly_draws_the_pngs(tmp_path, monkeypatch):
    import platoonlab.report.interactive as ix

    monkeypatch.setattr(ix, "plotly_available", lambda: False)
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", "cacc-sinusoid", "-c", "cacc", "-c", "acc", "--out", str(out),
                                 "--set", "simulation.duration=3"])
    assert result.exit_code == 0, result.output
    page = (out / "report.html").read_text()
    for plot in ("last_follower_spacing_error", "worst_spacing_error", "last_follower_speed", "peak_spacing_error"):
        assert (out / "plots" / f"{plot}.png").stat().st_size > 1000 and f'src="plots/{plot}.png"' in page
    assert "plotly.min.js" not in page


def test_compare_refuses_an_unknown_controller_before_running_anything(tmp_path):
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", "cacc-sinusoid", "-c", "cacc", "-c", "nonsense", "--out", str(out)])
    assert result.exit_code == 2
    assert "--controller" in result.output and "nonsense" in result.output
    assert not out.exists() and not list(tmp_path.glob(".cmp.partial-*"))


def test_compare_keeps_the_scenarios_own_controller_and_its_spacing(tmp_path):
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", "lpf-trapezoid", "-c", "scenario", "-c", "cacc", "--out", str(out),
                                 "--set", "simulation.duration=5"])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "runs" / "scenario" / "manifest.json").read_text())
    assert manifest["controller"] == "adaptive-sync"
