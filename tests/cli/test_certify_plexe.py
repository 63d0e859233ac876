"""`platoonlab certify` for the PLEXE loops (run/certify_cascade.py): every claim by two methods,
and `certify tuned.toml` confirming what `tune` claimed for a tuned CACC."""

import json

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from typer.testing import CliRunner

from platoonlab.analysis.cascade import string_check, string_margin
from platoonlab.analysis.cascade_checks import confirm_string_margin, routh_hurwitz, sweep_peak
from platoonlab.cli import app
from platoonlab.run.certify import certify_scenario
from platoonlab.run.certify_cascade import cascade_form
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

runner = CliRunner()


def test_routh_hurwitz_against_the_roots_and_the_third_order_closed_form():
    """a3 s^3 + a2 s^2 + a1 s + a0 (a3 > 0) is Hurwitz iff every a > 0 and a2 a1 > a3 a0."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        c = rng.uniform(-0.5, 2.0, size=4)
        c[3] = abs(c[3]) + 0.1
        closed = bool(np.all(c > 0) and c[2] * c[1] > c[3] * c[0])
        assert routh_hurwitz(Polynomial(c)) == closed
    for _ in range(300):  # higher degrees against numpy's roots
        roots = rng.normal(size=3) + 1j * rng.normal(size=3)
        c = np.real(np.poly(np.concatenate([roots, roots.conj(), rng.normal(size=rng.integers(0, 3))])))[::-1]
        assert routh_hurwitz(Polynomial(c)) == bool(np.all(Polynomial(c).roots().real < 0))
    assert not routh_hurwitz(Polynomial([1.0, 1.0, 1.0, 1.0]))  # roots -1, +-j: not strictly stable


@pytest.mark.parametrize("name, tau_c", [("cacc-sinusoid", 1.25), ("consensus-sinusoid", 3.0145)])
def test_the_sweep_sees_the_crossing_that_the_grid_free_test_finds(name, tau_c):
    form = cascade_form(build_model(load(name)))
    found = string_margin(form, high=5.0 * (1 - 1e-6), resolution=1e-3, fast=False)
    assert found == pytest.approx(tau_c, abs=1e-3)
    check = confirm_string_margin(form, found, 5.0)
    assert check["confirmed"] and check["peak_below"] <= 1 + 1e-9 < check["peak_above"]
    # the witness of (4) beyond the margin is where the sweep peaks
    witness = string_check(form, 1.05 * found)["per_follower"][0]["witness"]
    assert np.isfinite(witness) and sweep_peak(form, 1.05 * found)[0] > 1


def test_certify_cacc_confirms_every_margin(tmp_path):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "cacc-sinusoid", "--tau", "0.2", "--horizon", "100", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["loop"] == "cascade" and cert["controller"] == "cacc" and not cert["findings"]
    assert cert["exact_constant"] is None  # infinite: only beacons of other vehicles are delayed
    assert cert["internal_stability"]["applies"] and cert["internal_stability"]["stable_at_every_delay"]
    assert cert["simulation_near_exact"]["converges_below"]  # the engine, every link 5 s old
    sm = cert["string_margin"]
    assert sm["value"] == pytest.approx(1.25, abs=1e-3) and sm["confirmed"] and sm["confirmed_by_4"]
    assert cert["string_stability"]["tau"]["verdict"] == "stable"
    assert (out / "plots" / "string_gain.png").is_file()
    from platoonlab.report.certificate import certificate_section

    assert "string_gain.png" in certificate_section(cert, "plots") and "1.2500 s" in certificate_section(cert)


@pytest.mark.parametrize("args, field", [(["--printed"], "--printed"), (["--gains", "final"], "--gains"),
                                         (["--grouping", "common"], "--grouping"), (["--tau", "inf"], "--tau"),
                                         (["--set", "topology.type=blf"], "topology.type")])
def test_options_a_plexe_loop_does_not_take_exit_2_naming_them(tmp_path, args, field):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "cacc-sinusoid", *args, "--out", str(out)])
    assert result.exit_code == 2 and field in result.output, result.output
    assert not out.exists()


def test_certify_consensus_with_its_delay_dependent_form():
    cert = certify_scenario(load("consensus-sinusoid"), tau=0.2, horizon=100.0)
    assert cert["age_dependent"] and not cert["findings"]
    assert cert["simulation_near_exact"]["converges_below"]  # standing equilibrium, every link 5 s old
    assert cert["string_margin"]["value"] == pytest.approx(3.0145, abs=1e-3) and cert["string_margin"]["confirmed"]
    assert cert["string_stability"]["tau"]["sweep_peak"] == pytest.approx(860 / 940, rel=1e-9)  # G_i(0)


@pytest.mark.slow
def test_certify_tuned_toml_confirms_what_tune_claims_for_a_cacc(tmp_path):
    out = tmp_path / "tuned"
    result = runner.invoke(app, ["tune", "cacc-sinusoid", "--out", str(out), "--budget", "3", "--runs", "0",
                                 "--tau", "0.2"])
    assert result.exit_code == 0, result.output
    claims = json.loads((out / "tune.json").read_text())["claims"]
    cert = certify_scenario(load(str(out / "tuned.toml")), tau=0.2, horizon=100.0)
    assert not cert["findings"]
    assert claims["exact_margin"] is None and cert["exact_constant"] == float("inf")
    assert cert["internal_stability"]["stable_at_every_delay"] and cert["simulation_near_exact"]["agrees"]
    assert cert["string_margin"]["value"] == pytest.approx(claims["string_margin"], abs=1e-3)
    assert cert["string_margin"]["confirmed"]
    assert claims["string_stable_at_nominal"] == (cert["string_stability"]["tau"]["verdict"] == "stable")
    assert cert["string_stability"]["tau"]["sweep_peak"] == pytest.approx(claims["string_amplification"], abs=1e-3)


def test_certify_a_component_with_a_linear_form(tmp_path):
    """The IDM of examples/ (a third party's component): certified through its own linear form,
    as `tune` tunes it. Its delays are feed-forward (no margin); string unstable already
    without delay, which the grid-free test and the frequency sweep both say."""
    from pathlib import Path

    scenario = Path(__file__).resolve().parents[2] / "examples/platoonlab-examples/scenarios/idm-trapezoid.toml"
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", str(scenario), "--tau", "0.15", "--horizon", "100", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["loop"] == "cascade" and cert["law"] == "component" and cert["controller"] == "idm"
    assert cert["exact_constant"] is None and cert["internal_stability"]["stable_at_every_delay"]
    assert cert["simulation_near_exact"]["converges_below"]
    sm = cert["string_margin"]
    assert sm["none"] and sm["verdict_at_zero"] == "unstable" and sm["sweep_peak_at_zero"] > 1.0 and sm["confirmed"]
    assert not cert["findings"]
    assert (out / "plots" / "string_gain.png").is_file()
