"""The grid of a campaign: --vary parsing, grid and zip, and bad grids refused before any work."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from typer.testing import CliRunner

from platoonlab.campaign.grid import parse_vary, points, split_values
from platoonlab.campaign.spec import build_campaign, point_seed
from platoonlab.campaign.summary import describe, wilson
from platoonlab.cli import app
from platoonlab.core.errors import InputError


def test_values_split_at_top_level_commas_only():
    assert split_values('a,{b=1,c=2},[3,4],"x,y"') == ["a", "{b=1,c=2}", "[3,4]", '"x,y"']
    axis = parse_vary('network.loss={type="bernoulli",p=0.1},{type="bernoulli",p=0.3}')
    assert axis.values == ({"type": "bernoulli", "p": 0.1}, {"type": "bernoulli", "p": 0.3})
    assert parse_vary("controller.type=cacc,ploeg").values == ("cacc", "ploeg")
    assert parse_vary("network.period=0.1,0.2").values == (0.1, 0.2)


def test_grid_is_every_combination_first_axis_slowest_and_zip_pairs():
    a, b = parse_vary("x=1,2"), parse_vary("y=a,b,c")
    assert points([a, b], zipped=False) == [{"x": 1, "y": v} for v in "abc"] + [{"x": 2, "y": v} for v in "abc"]
    c = parse_vary("z=10,20")
    assert points([a, c], zipped=True) == [{"x": 1, "z": 10}, {"x": 2, "z": 20}]


def test_point_seeds_depend_on_the_point_values_not_their_position():
    s1 = point_seed(1, {"network.period": 0.1})
    assert s1 == point_seed(1, {"network.period": 0.1})
    assert s1 != point_seed(1, {"network.period": 0.2}) and s1 != point_seed(2, {"network.period": 0.1})


def test_a_sweep_table_in_the_scenario_file_is_the_grid(tmp_path: Path):
    from platoonlab.scenario.load import library_text

    text = library_text("lpf-trapezoid") + ('\n[sweep]\nmode = "zip"\nruns = 3\n'
                                            'vary = { "network.period" = [0.1, 0.2], "platoon.lag" = [0.4, 0.5] }\n')
    path = tmp_path / "s.toml"
    path.write_text(text)
    campaign = build_campaign(str(path))
    assert campaign.zipped and campaign.runs == 3
    assert campaign.points == [{"network.period": 0.1, "platoon.lag": 0.4}, {"network.period": 0.2, "platoon.lag": 0.5}]
    # `run` ignores the table: the base scenario validates with it.
    assert CliRunner().invoke(app, ["validate", str(path)]).exit_code == 0


BAD = [
    (["--vary", "network.losss.p=0.1,0.2"], "--vary network.losss"),  # unknown key
    (["--vary", "network.period=fast,slow"], "--vary network.period"),  # wrong type
    (["--vary", "network.period="], "--vary network.period"),  # empty list
    (["--vary", "network.period=0.1,0.1"], "appears twice"),  # a value twice
    (["--vary", "network.period=0.1,0.2", "--vary", "network.period=0.3"], "varied twice"),  # duplicate key
    (["--vary", "seed=1,2"], "cannot be varied"),
    (["--vary", "network.period=0.1,0.2", "--vary", "platoon.lag=0.5", "--zip"], "--zip"),
    (["--vary", "network.period=0.1,-0.2"], "--vary network.period"),  # out of range at one point
    (["--vary", "network.period=0.1", "--runs", "0"], "--runs"),
    (["--vary", "network.period=0.1", "--jobs", "0"], "--jobs"),
    (["--vary", "network.period=0.1", "--plot", "nonsense"], "--plot"),
]


@pytest.mark.parametrize("args, needle", BAD, ids=[b[1] + str(i) for i, b in enumerate(BAD)])
def test_bad_grids_exit_2_with_one_line_and_no_folder(args, needle, tmp_path: Path):
    out = tmp_path / "c"
    result = CliRunner().invoke(app, ["sweep", "lpf-trapezoid", *args, "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], result.output
    assert not out.exists()


def test_a_point_error_names_the_axis_and_the_point():
    with pytest.raises(InputError) as err:
        build_campaign("lpf-trapezoid", ["network.period=0.1,-0.5"])
    assert err.value.field == "--vary network.period" and "network.period=-0.5" in err.value.message


def test_wilson_interval_matches_the_published_values():
    # Wilson (1927) score intervals at 95 %, as tabulated by Newcombe (1998), Table I.
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)


def test_mean_interval_is_students_t_and_percentiles_skip_nan():
    rng = np.random.default_rng(5)
    x = rng.normal(3.0, 2.0, 40)
    d = describe(np.concatenate([x, [np.nan, np.nan]]))
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert d["n"] == 40 and d["ci_low"] == pytest.approx(lo, rel=1e-12) and d["ci_high"] == pytest.approx(hi, rel=1e-12)
    assert d["p50"] == pytest.approx(np.median(x)) and d["std"] == pytest.approx(np.std(x, ddof=1))
    assert math.isnan(describe(np.array([np.nan]))["mean"])


def test_a_base_that_needs_the_grid_to_be_valid_is_accepted():
    # The loss model's p is the axis: the base alone (bernoulli without p) is not a scenario.
    campaign = build_campaign("lpf-trapezoid", ["network.loss.p=0,0.2"], overrides=["network.loss.type=bernoulli"])
    assert [p["network.loss.p"] for p in campaign.points] == [0, 0.2]
    assert 'type = "bernoulli"' in campaign.base_toml
    from platoonlab.campaign.spec import campaign_point

    assert campaign_point(campaign, 1).scenario.network.loss.p == 0.2
