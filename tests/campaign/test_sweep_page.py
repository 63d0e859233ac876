"""The sweep page: flat metrics are not zoomed into their noise and are said to be flat,
integer parameters read as integers, and a verdict opens the page and the terminal summary.
Summary rows are written by hand (known means), so each expectation is set here."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib import pyplot as plt

from platoonlab.campaign import build_campaign
from platoonlab.campaign import plots as campaign_plots
from platoonlab.campaign.report import sweep_verdict, write_campaign_report


@pytest.fixture(scope="module")
def campaign():
    return build_campaign("lpf-trapezoid", ["platoon.followers=4,8,16", "network.loss.p=0,0.3"],
                          overrides=["network.loss.type=bernoulli"], runs=10)


def _rows(campaign, spacing, gap):
    """Summary rows: spacing_error_max and min_gap means per point (followers, loss), +-1 % bands."""
    rows = []
    for p, values in enumerate(campaign.points):
        e, g = spacing(values), gap(values)
        row = {"point": p, "label": campaign.point_label(p), "runs": 10,
               "platoon.followers": float(values["platoon.followers"]), "network.loss.p": values["network.loss.p"],
               "collision_probability": 0.1 if values["network.loss.p"] > 0 else 0.0, "collision_probability_n": 10,
               "collision_probability_low": 0.0, "collision_probability_high": 0.4}
        for name, m in (("spacing_error_max", e), ("min_gap", g)):
            row.update({f"{name}_mean": m, f"{name}_ci_low": m * 0.9999, f"{name}_ci_high": m * 1.0001,
                        f"{name}_p5": m * 0.99, f"{name}_p95": m * 1.01})
        rows.append(row)
    return rows


def _noise(values):
    """A 4th-decimal wobble, the same for a given point (as Monte Carlo noise looks)."""
    return 1e-4 * np.sin(3.0 * values["platoon.followers"] + 10 * values["network.loss.p"])


def test_a_flat_metric_is_shown_on_a_sensible_range_and_said_flat(campaign, tmp_path, monkeypatch):
    rows = _rows(campaign, lambda v: 0.9372 + _noise(v), lambda v: 5.0 - 0.1 * v["network.loss.p"] * v["platoon.followers"])
    limits = {}
    real = campaign_plots.save_figure

    def keep(fig, path):
        limits[path.stem] = (fig.axes[0].get_ylim(), [t.get_text() for t in fig.axes[0].get_xticklabels()])
        return real(fig, path)

    monkeypatch.setattr(campaign_plots, "save_figure", keep)
    plots = dict((p.stem, c) for p, c in campaign_plots.write_campaign_plots(campaign, rows, tmp_path))
    (lo, hi), ticks = limits["spacing_error_max-vs-platoon_followers"]
    assert hi - lo >= 0.1 * 0.9372 - 1e-12  # +-5 % of the value, not the 1e-4 wobble
    assert lo <= 0.9372 * 0.99 and hi >= 0.9372 * 1.01  # the bands stay inside
    assert "Flat" in plots["spacing_error_max-vs-platoon_followers"]
    assert ticks == ["4", "8", "16"]  # a follower count is an integer
    (lo, hi), _ = limits["min_gap-vs-platoon_followers"]  # a real effect (5.0 to 4.52 m) keeps its autoscale
    assert hi - lo < 2.5 and "Flat" not in plots["min_gap-vs-platoon_followers"]
    plt.close("all")

    page = write_campaign_report(campaign, rows, tmp_path, list(campaign_plots.write_campaign_plots(
        campaign, rows, tmp_path))).read_text()
    body = page.split("<body>", 1)[1]
    assert body.index('id="verdict"') < body.index("<h2>")  # the verdict comes before every section
    verdict = re.search(r'<div class="verdict" id="verdict"><p>(.*?)</p>', body).group(1)
    assert "spacing error max 0.9372 m at every point" in verdict
    assert "min gap from 4.52 m (platoon.followers=16, network.loss.p=0.3) to 5 m" in verdict
    assert "3 of 60 runs collided" in verdict  # 0.1 x 10 runs at each of the 3 lossy points
    assert "no effect on it here" in body
    table = body.split("<h2>Results per point</h2>", 1)[1].split("</table>", 1)[0]
    first_cells = re.findall(r"<tr><td class='row'>([^<]*)</td>", table)
    assert first_cells[:3] == ["4", "4", "8"]  # 4, not 4.0


def test_rounding_noise_around_zero_is_flat_not_a_trend(campaign):
    rows = _rows(campaign, lambda v: 5e-13 * (1 + _noise(v) * 1e3), lambda v: 5.0 - v["network.loss.p"])
    v = sweep_verdict(campaign, rows)
    assert "spacing error max 0 m at every point" in v.sentence and "nothing excites it" in v.warnings[0]


def test_no_warning_when_every_metric_moves(campaign):
    rows = _rows(campaign, lambda v: 0.5 + 0.01 * v["platoon.followers"], lambda v: 5.0 - v["network.loss.p"])
    v = sweep_verdict(campaign, rows)
    assert v.warnings == () and "spacing error max from 0.54 m" in v.sentence
