"""`platoonlab run --certify`: the certificate lands in the run folder and its report."""

import json

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app

runner = CliRunner()


@pytest.mark.slow
def test_run_with_certify_adds_the_certificate_section(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", "lpf-trapezoid-linear", "--set", "platoon.followers=2",
                                 "--set", "simulation.duration=20", "--certify", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate" / "certificate.json").read_text())
    assert {b["condition"].split(" (")[0] for b in cert["bounds"]} == {"reference"}  # printed: --printed only
    assert all(b["sound"] and b["accepted"] for b in cert["bounds"])
    html = (out / "report.html").read_text()
    assert "Delay certificates" in html and "certificate/plots/bounds.png" in html
    assert (out / "certificate" / "plots" / "bounds.png").is_file()
