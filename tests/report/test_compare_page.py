"""The compare page: a verdict naming the best and worst controller, and `compare --force`
over an earlier comparison replacing it whole (no run of a controller left from before)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.report.compare import compare_verdict

runner = CliRunner()


def test_the_verdict_names_the_best_and_worst_controller_and_the_collisions():
    table = {"cacc": {"spacing_error_max": 0.036, "min_gap": 4.96, "collisions": 0},
             "acc": {"spacing_error_max": 2.1, "min_gap": 39.5, "collisions": 0},
             "bad": {"spacing_error_max": 7.0, "min_gap": -0.4, "collisions": 2}}
    v = compare_verdict("cacc-sinusoid", table)
    assert v.sentence.startswith("3 controllers on cacc-sinusoid: spacing error up to 0.036 m with cacc (the smallest)")
    assert "7 m with bad (the largest)" in v.sentence and "smallest gap -0.4 m (bad)" in v.sentence
    assert "collisions: bad 2" in v.sentence and v.warnings == ("bad collided",)
    calm = compare_verdict("s", {k: table[k] for k in ("cacc", "acc")})
    assert "no collision" in calm.sentence and calm.warnings == ()


def test_compare_force_over_an_earlier_comparison_replaces_it(tmp_path):
    out = tmp_path / "cmp"
    short = ["--set", "simulation.duration=3"]
    first = runner.invoke(app, ["compare", "cacc-sinusoid", "-c", "cacc", "-c", "ploeg", "-c", "acc", "--out", str(out),
                                *short])
    assert first.exit_code == 0, first.output
    again = runner.invoke(app, ["compare", "cacc-sinusoid", "-c", "cacc", "-c", "ploeg", "--out", str(out), *short])
    assert again.exit_code == 2 and "--force" in again.output
    forced = runner.invoke(app, ["compare", "cacc-sinusoid", "-c", "ploeg", "-c", "cacc", "--out", str(out), "--force",
                                 *short])
    assert forced.exit_code == 0, forced.output
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["cacc", "ploeg"]  # acc's run is gone
    assert list(json.loads((out / "compare.json").read_text())["metrics"]) == ["ploeg", "cacc"]
    page = (out / "report.html").read_text()
    assert page.index('id="verdict"') < page.index("<table") and "2 controllers on cacc-sinusoid" in page
    assert "2 controllers on cacc-sinusoid" in forced.output and "acc" not in page.replace("cacc", "")
