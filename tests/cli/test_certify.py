"""`platoonlab certify`: the LMI bound below the empirical margin, string stability, errors."""

import json

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app

runner = CliRunner()
SETS = ["--set", "platoon.followers=3", "--set", "controller.gains=[1.0, 2.0, 0.5]"]


def _bound(cert, condition, delays):
    return next(b for b in cert["bounds"] if b["condition"].startswith(condition) and b["delays"] == delays)


def test_certify_compares_the_sound_bound_with_the_exact_margin_of_its_class(tmp_path):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", *SETS, "--horizon", "150", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    exact = cert["exact"]["constant"]
    assert exact["value"] == pytest.approx(0.4090, abs=1e-3)  # the one-link equation, tests/helpers.py
    assert "closed form" in exact["method"] and cert["exact"]["sampled"]["value"] == pytest.approx(0.906, abs=2e-3)
    assert cert["collocation"]["M"] == 24 and cert["collocation"]["agrees"]
    assert [b["delays"] for b in cert["bounds"]] == ["constant", "sinusoid", "sawtooth"]
    for b in cert["bounds"]:
        assert b["sound"] and b["accepted"] and b["why"] and not b["exceeds_exact"]
        assert 0.5 < b["ratio"] <= 1.0 and b["value"] == pytest.approx(b["ratio"] * b["exact_of_class"])
    assert cert["bounds"][0]["ratio"] > 0.85
    # The sawtooth class contains t mod h and the constants: bounded by the smaller (the constant) margin.
    assert cert["bounds"][2]["exact_of_class"] == pytest.approx(exact["value"])
    near = cert["simulation_near_exact"]
    assert near["converges_below"] and near["diverges_above"] and near["below"] < exact["value"] < near["above"]
    assert "printed_conditions" not in cert and "empirical" not in cert  # on request only
    assert not any("theorem" in b["condition"] for b in cert["bounds"])
    assert cert["string_stability"]["peak_spacing_error_gain"][0] > 1.0
    for name in ("bounds", "string_stability"):
        assert (out / "plots" / f"{name}.png").stat().st_size > 1000


@pytest.mark.slow
def test_printed_theorems_only_on_request_never_accepted(tmp_path):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", *SETS, "--printed", "--empirical",
                                 "--horizon", "150", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    printed = [b for b in cert["printed_conditions"] if "delays" in b]
    assert {b["delays"] for b in printed} == {"constant", "sinusoid"}
    for b in printed:
        assert not b["sound"] and not b["accepted"] and "dimensionally inconsistent" in b["condition"]
    emp = cert["empirical"]
    ref = _bound(cert, "reference", "constant")
    assert ref["value"] <= emp["constant"] <= cert["exact"]["constant"]["value"] + 0.005
    att = cert["attenuation"]
    assert att["theorem2_below_exact"] and not att["theorem2"]["accepted"]
    assert any("theorem 2" in f for f in cert["findings"]) and "FINDING" in result.output
    assert (out / "plots" / "eta_grid.png").stat().st_size > 1000


@pytest.mark.slow
def test_resilient_scenario_gets_the_reference_and_theorem3_on_request(tmp_path):
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "resilient-nominal-lpf", "--set", "platoon.followers=3",
                                 "--printed", "--horizon", "100", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["controller"] == "resilient" and cert["m"] == 1
    # L-P-F with age compensation is a cascade whose delayed terms sit below the diagonal: every
    # eigenvalue of the coupling is 0, stable for every constant delay (exact margin: none).
    assert cert["exact"]["constant"]["value"] is None
    assert cert["simulation_near_exact"]["converges_below"]
    th3 = next(b for b in cert["printed_conditions"] if b["condition"].startswith("theorem 3"))
    assert not th3["accepted"] and th3["value"] > 0
    assert _bound(cert, "reference", "constant")["accepted"]
    # no exact margin brackets the search: its 2 s ceiling is said as a cap, never as tau* = 2.0000 s
    for delays in ("constant", "sawtooth"):
        assert _bound(cert, "reference", delays)["search_cap"] == 2.0
    assert "tau* >= 2 s (search cap)" in result.output and "tau* = 2.0000" not in result.output
    assert "exact margin, one constant delay on every link: none (stable at every delay)" in result.output
    assert "q = 0, m = 1 (delay terms on leader links, on neighbour links)" in result.output
    assert "tau* = " not in result.output and "LMI check" in result.output


@pytest.mark.slow
def test_no_string_stability_at_a_delay_where_the_loop_itself_is_unstable(tmp_path):
    """br-trapezoid's loop is unstable above 0.098 s (exact margin); its beacons (0.1 s period,
    latency up to 0.05 s, br-trapezoid.toml) give information up to 0.15 s old."""
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "br-trapezoid", "--horizon", "100", "--out", str(out)])
    assert result.exit_code == 0, result.output
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["exact"]["constant"]["value"] == pytest.approx(0.0983, abs=5e-4)
    assert cert["scenario_delay"]["value"] == pytest.approx(0.15)
    assert cert["string_stability"]["unstable"] and "peak_spacing_error_gain" not in cert["string_stability"]
    assert "peak gains" not in result.output and "the loop itself is unstable" in result.output
    assert "UNSTABLE there" in result.output
    assert not (out / "plots" / "string_stability.png").exists() and (out / "plots" / "bounds.png").is_file()
    from platoonlab.report.certificate import certificate_section

    html = certificate_section(cert, "plots")
    assert "string_stability.png" not in html and "<strong>unstable</strong> there" in html
    header = html.split("<table>", 1)[1].split("</tr>", 1)[0]
    assert "<th></th>" not in header and header.count("<th") == 10  # no empty column


def test_bad_certify_options_name_the_option(tmp_path):
    for args, field in ((["--gains", "median"], "--gains"), (["--grouping", "pairs"], "--grouping"),
                        (["--tau", "0"], "--tau")):
        result = runner.invoke(app, ["certify", "lpf-trapezoid-linear", *args])
        assert result.exit_code == 2 and field in result.output, result.output


def test_certify_refuses_controllers_it_does_not_cover(tmp_path):
    # a PLEXE law with a fallback switches law on stale links: no linear form (PLEXE loops: test_certify_plexe.py)
    result = runner.invoke(app, ["certify", "cacc-braking-lossy"])
    assert result.exit_code == 2 and "controller.fallback.kind" in result.output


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


def test_a_per_link_lmi_too_large_to_solve_is_refused_at_once_with_its_size(tmp_path):
    """7 followers L-P-F: 13 delay terms x 21 states, (1 + 2 * 13) * 21 * 22 / 2 = 6237 variables and
    14 * 21 = 294 rows (most of an hour of solves before the limit); nothing is written."""
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "lpf-trapezoid", "--grouping", "per-link", "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --grouping: per-link"), lines
    assert "6237 variables and 294 rows" in lines[0] and "use --grouping single or common or fewer followers" in lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("extra,size", [([], "1155 variables and 63 rows"),
                                        (["--set", "platoon.followers=3", "--gains", "box"],
                                         "225 variables and 216 rows (2 delay terms x 9 states x 8 vertices)")])
def test_a_common_lmi_too_large_to_solve_within_a_minute_is_refused_at_once(extra, size, tmp_path):
    """7 followers: 11 min of solves; 3 followers over the 8 vertices of the gain box: 3 min
    (run/certify.py's measured sizes). Refused before any solve; nothing is written."""
    out = tmp_path / "cert"
    result = runner.invoke(app, ["certify", "lpf-trapezoid", "--grouping", "common", *extra, "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --grouping: common"), lines
    assert size in lines[0] and "limit of 400 variables and 40 rows" in lines[0], lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []
