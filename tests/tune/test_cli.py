"""`platoonlab tune` end to end: the targets of issue 29 on lpf-trapezoid and cacc-sinusoid, the
independent confirmation by `platoonlab certify` and by the engine, and bad options."""

import json
import tomllib

import pytest
from typer.testing import CliRunner

from platoonlab.run.delay_margin import converges, fixed_gain_controller
from platoonlab.cli import app
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

runner = CliRunner()


@pytest.fixture(scope="module")
def lpf(tmp_path_factory):
    """The search is stopped by differential evolution's iterations, not by --budget (600 s):
    the same trials on any machine, whatever its load (seed 0)."""
    out = tmp_path_factory.mktemp("tune") / "lpf"
    result = runner.invoke(app, ["tune", "lpf-trapezoid", "--out", str(out), "--budget", "600", "--runs", "2"])
    assert result.exit_code == 0, result.output
    return out, json.loads((out / "tune.json").read_text())


def test_lpf_margin_is_at_least_one_and_a_half_times_the_built_in_while_string_stable(lpf):
    _, tune = lpf
    claims = tune["claims"]
    assert claims["exact_margin_original"] == pytest.approx(0.19759, abs=1e-4)
    assert claims["exact_margin"] >= 1.5 * claims["exact_margin_original"]
    assert claims["string_stable_at_nominal"] and tune["chosen"]["peak"] <= 1.0
    assert claims["string_margin_confirmed"] and claims["string_margin"] > tune["nominal_delay"]
    assert claims["exact_margin_agrees"]  # analysis/exact_margin.py on the 21-state loop
    assert 0 < claims["lmi_bound"] <= claims["exact_margin"]  # sound: below the exact margin
    assert claims["simulation_agrees"]
    assert tune["chosen"]["tracking"] <= tune["original"]["tracking"] * (1 + 1e-9)
    v = tune["verification"]
    assert v["original"]["runs"] == 2 and v["tuned"]["runs"] == 2
    for name in ("tuned.toml", "original.toml", "report.html", "plots/pareto.png", "verification/summary.csv"):
        assert (lpf[0] / name).is_file(), name


def test_tuned_toml_is_loadable_and_holds_the_chosen_gains(lpf):
    out, tune = lpf
    data = tomllib.loads((out / "tuned.toml").read_text())
    values = tune["chosen"]["values"]
    assert data["controller"]["gains"] == pytest.approx([values[f"controller.gains.{k}"] for k in range(3)])
    load(str(out / "tuned.toml"))


def test_certify_confirms_the_claimed_margin_of_tuned_toml(lpf, tmp_path):
    out, tune = lpf
    cert_dir = tmp_path / "cert"
    result = runner.invoke(app, ["certify", str(out / "tuned.toml"), "--horizon", "200", "--out", str(cert_dir)])
    assert result.exit_code == 0, result.output
    cert = json.loads((cert_dir / "certificate.json").read_text())
    assert cert["exact_constant"] == pytest.approx(tune["claims"]["exact_margin"], rel=1e-6)
    assert cert["simulation_near_exact"]["agrees"]
    lmi = next(b for b in cert["bounds"] if b["delays"] == "constant")
    assert lmi["accepted"] and lmi["value"] == pytest.approx(tune["claims"]["lmi_bound"], abs=0.01)


def test_engine_decays_at_0_95_and_grows_at_1_05_of_the_tuned_margin(lpf):
    """The engine with every link delayed (prescribed mode, as `platoonlab run --set network=...`)."""
    out, tune = lpf
    loaded = load(str(out / "tuned.toml"))
    margin = tune["claims"]["exact_margin"]
    gains = [tune["chosen"]["values"][f"controller.gains.{k}"] for k in range(3)]
    links = build_model(loaded).links
    law = fixed_gain_controller(links, [gains] * links.size)
    # 1 mm off formation, 300 s (tune's own check: 1e-9 m, 200 s); below 1e-9 m the 300 s run's
    # positions (~6 km) leave the error at rounding noise, where the criterion reads no decay
    assert converges(loaded, 0.95 * margin, "constant", 300.0, law, displacement=1e-3)
    assert not converges(loaded, 1.05 * margin, "constant", 300.0, law, displacement=1e-3)


def test_cacc_string_margin_is_at_least_one_and_a_half_times_the_built_in(tmp_path):
    """CACC: only beacons are delayed, the cascade is stable at every delay (margin inf); the delay
    objective is the largest delay keeping it string stable."""
    out = tmp_path / "cacc"
    result = runner.invoke(app, ["tune", "cacc-sinusoid", "--out", str(out), "--budget", "600", "--runs", "0",
                                 "--tau", "0.2", "--constraint", "string-stable", "--constraint", "tracking",
                                 "--constraint", "u-max"])
    assert result.exit_code == 0, result.output
    tune = json.loads((out / "tune.json").read_text())
    assert tune["claims"]["exact_margin"] is None and tune["claims"]["exact_margin_original"] is None  # inf
    original = tune["original"]["string_margin"]
    assert 1.0 < original < 1.5
    assert tune["claims"]["string_margin"] >= 1.5 * original and tune["claims"]["string_margin_confirmed"]
    assert tune["claims"]["u_within_limits"] and tune["chosen"]["u_peak"] <= 2.5


@pytest.mark.parametrize("args, field", [
    (["--objective", "fastest"], "--objective"),
    (["--constraint", "comfort"], "--constraint"),
    (["--budget", "-1"], "--budget"),
    (["--tau", "-0.1"], "--tau"),
    (["--params", "controller.k_p"], "--params"),
    (["--bounds", "controller.gains.0=3:1"], "--bounds"),
    (["--bounds", "controller.gains.0"], "--bounds"),
])
def test_bad_options_exit_2_with_one_line_and_write_nothing(tmp_path, args, field):
    out = tmp_path / "t"
    result = runner.invoke(app, ["tune", "lpf-trapezoid", "--out", str(out), *args])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and field in lines[0], result.output
    assert not out.exists()


def test_a_controller_without_a_linear_form_is_refused(tmp_path):
    result = runner.invoke(app, ["tune", "resilient-nominal-lpf", "--out", str(tmp_path / "t")])
    assert result.exit_code == 2 and "controller.type" in result.output, result.output
    assert not (tmp_path / "t").exists()


def test_a_subset_of_the_parameters_is_verified_by_the_campaign(tmp_path):
    """--params: the untuned parameters keep their value, and the campaign varies only the tuned ones
    (it refused a value given twice)."""
    out = tmp_path / "t"
    result = runner.invoke(app, ["tune", "cacc-sinusoid", "--out", str(out), "--params", "controller.c1",
                                 "--budget", "2", "--runs", "2", "--tau", "0.2"])
    assert result.exit_code == 0, result.output
    tune = json.loads((out / "tune.json").read_text())
    assert tune["chosen"]["values"]["controller.xi"] == tune["original"]["values"]["controller.xi"]
    assert tune["verification"]["tuned"]["runs"] == 2
