"""`platoonlab certify`: the LMI bound below the empirical margin, string stability, errors."""

import json

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app

runner = CliRunner()
SETS = ["--set", "platoon.followers=3", "--set", "controller.gains=[1.0, 2.0, 0.5]"]


@pytest.mark.slow
def test_certify_puts_the_certificate_below_the_empirical_margin(tmp_path):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", *SETS, "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    lmi, emp = cert["lmi_reference"]["tau"], cert["empirical"]["constant"]
    assert cert["lmi_reference"]["accepted"] and not cert["lmi_exceeds_empirical"]
    assert 0.3 < lmi <= emp <= 0.41  # exact margin of this loop: 0.409 s
    assert emp < cert["empirical"]["sinusoid_bound"]  # a varying delay of the same bound is easier
    assert cert["string_stability"]["peak_spacing_error_gain"][0] > 1.0


def test_certify_refuses_controllers_it_does_not_cover(tmp_path):
    result = runner.invoke(app, ["certify", "cacc-sinusoid"])
    assert result.exit_code == 2 and "controller.type" in result.output


def test_certify_refuses_an_existing_out_before_computing(tmp_path):
    out = tmp_path / "cert"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", "--out", str(out)])
    assert result.exit_code == 2 and "already exists" in result.output
    result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", "--out", str(out), "--force"])
    assert result.exit_code == 2 and "certificate.json" in result.output
    assert (out / "keep.txt").read_text() == "mine"
