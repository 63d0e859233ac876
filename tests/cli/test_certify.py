"""`platoonlab certify`: the LMI bound below the empirical margin, string stability, errors."""

import json

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app

runner = CliRunner()
SETS = ["--set", "platoon.followers=3", "--set", "controller.gains=[1.0, 2.0, 0.5]"]


def _bound(cert, condition, delays):
    return next(b for b in cert["bounds"] if b["condition"].startswith(condition) and b["delays"] == delays)


@pytest.mark.slow
def test_certify_puts_the_reference_below_the_empirical_margin_and_flags_the_printed_theorems(tmp_path):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", *SETS, "--horizon", "150", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    ref, emp = _bound(cert, "reference", "constant"), cert["empirical"]["constant"]
    assert ref["accepted"] and not ref["exceeds_empirical"]
    assert 0.3 < ref["value"] <= emp <= 0.41  # exact margin of this loop: 0.409 s
    assert emp < cert["empirical"]["sinusoid_bound"]  # a varying delay of the same bound is easier
    assert _bound(cert, "reference", "sinusoid")["value"] <= cert["empirical"]["sinusoid_bound"]
    # Theorem 2 as printed: a gamma below the exact L2 gain, reported as a finding.
    att = cert["attenuation"]
    assert att["theorem2_below_exact"] and att["reference"]["value"] >= att["exact_at_constant_delays"]
    assert any("theorem 2" in f for f in cert["findings"]) and "FINDING" in result.output
    assert cert["string_stability"]["peak_spacing_error_gain"][0] > 1.0
    assert len(cert["string_stability"]["time_domain_peak_error"]) == 3
    for name in ("bounds", "eta_grid", "string_stability"):
        assert (out / "plots" / f"{name}.png").stat().st_size > 1000


@pytest.mark.slow
def test_resilient_scenario_gets_theorem3_next_to_the_reference(tmp_path):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "resilient-nominal-lpf", "--set", "platoon.followers=3",
                                 "--horizon", "100", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["controller"] == "resilient" and cert["m"] == 1
    th3, ref = _bound(cert, "theorem 3", "constant"), _bound(cert, "reference", "constant")
    assert ref["accepted"] and ref["value"] <= cert["empirical"]["constant"] + 0.01
    assert th3["value"] > 0


def test_bad_certify_options_name_the_option(tmp_path):
    for args, field in ((["--gains", "median"], "--gains"), (["--grouping", "pairs"], "--grouping"),
                        (["--tau", "0"], "--tau")):
        result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", *args])
        assert result.exit_code == 2 and field in result.output, result.output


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
    assert result.exit_code == 2 and "keep.txt" in result.output and "did not write" in result.output
    assert (out / "keep.txt").read_text() == "mine"


def test_certify_refuses_other_scenario_kinds():
    result = runner.invoke(app, ["certify", "junction-random"])
    assert result.exit_code == 2 and "kind" in result.output
    result = runner.invoke(app, ["certify", "dmpc-paper"])  # a platoon scenario, with a controller it does not cover
    assert result.exit_code == 2 and "controller.type" in result.output
