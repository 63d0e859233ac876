"""The exact evaluations against closed forms and against independent code (analysis/cascade.py)."""

import math

import numpy as np
import pytest
from numpy.polynomial import Polynomial as P

from platoonlab.analysis.closed_loop import consensus_closed_loop
from platoonlab.analysis.exact_margin import exact_delay_margin
from platoonlab.network.topology import Links, adjacency
from platoonlab.analysis.cascade import follower_margin, string_certificate, string_check, delay_margin, _gain
from platoonlab.analysis.linear_form import consensus_form


def build_links(kind, n):
    return Links.from_adjacency(adjacency(kind, n))


def test_delayed_integrator_margin_is_pi_over_2k():
    # s + k e^{-s tau} = 0 crosses at w = k, tau = pi / (2 k)
    for k in (0.3, 1.0, 4.0):
        tau, w = follower_margin(P([0.0, 1.0]), P([k]))
        assert tau == pytest.approx(math.pi / (2 * k), rel=1e-12) and w == pytest.approx(k, rel=1e-12)


def test_margin_is_zero_when_unstable_without_delay_and_infinite_without_delayed_terms():
    assert follower_margin(P([-1.0, 1.0]), P([0.5]))[0] == 0.0
    assert follower_margin(P([1.0, 1.0]), P([0.0]))[0] == math.inf


@pytest.mark.parametrize("topology", ["lpf", "pf"])
@pytest.mark.parametrize("gains", [(1.0, 4.0, 2.0), (0.5, 2.0, 1.0), (2.0, 1.5, 0.3)])
def test_cascade_margin_equals_the_closed_loop_margin(topology, gains):
    """(3) on the cascade vs analysis/exact_margin.py on the platoon's 3N-state loop (modal form)."""
    links = build_links(topology, 6)
    lag = np.full(6, 0.5)
    ours = delay_margin(consensus_form(links, lag, gains))["value"]
    theirs = exact_delay_margin(consensus_closed_loop(links, lag, np.array(gains))).value
    assert ours == pytest.approx(theirs, rel=1e-9)


def test_cascade_margin_with_different_lags_equals_the_crossing_search():
    """Heterogeneous lags: the platoon's loop has no modal form; its crossing search + root count."""
    links = build_links("lpf", 5)
    lag = np.array([0.5, 0.3, 0.6, 0.45, 0.8])
    ours = delay_margin(consensus_form(links, lag, (1.0, 2.0, 0.5)))["value"]
    theirs = exact_delay_margin(consensus_closed_loop(links, lag, np.array([1.0, 2.0, 0.5])))
    assert "crossing" in theirs.method
    assert ours == pytest.approx(theirs.value, rel=1e-6)


def test_second_order_peak_is_one_exactly_at_damping_one_over_sqrt2():
    # G = w^2 / (s^2 + 2 zeta w s + w^2): sup |G| = 1 / (2 zeta sqrt(1 - zeta^2)) > 1 iff zeta < 1/sqrt(2)
    w = 2.0
    for zeta, verdict in ((0.72, "stable"), (0.69, "unstable"), (1.5, "stable")):
        d0 = P([w * w, 2 * zeta * w, 1.0])
        c = string_certificate(d0, P([0.0]), P([w * w]), P([0.0]), 0.0)
        assert c.verdict == verdict
        if verdict == "unstable":
            s = 1j * c.witness
            assert abs(w * w / (s * s + 2 * zeta * w * s + w * w)) > 1.0


def test_delayed_first_order_is_string_stable_iff_k_tau_at_most_one_half():
    """G = k / (s + k e^{-s tau}): |G| <= 1 iff w >= 2 k sin(w tau) for all w > 0, iff k tau <= 1/2
    (sin x <= x gives sufficiency; w -> 0 necessity)."""
    k = 1.0
    for tau, verdict in ((0.3, "stable"), (0.49, "stable"), (0.51, "unstable"), (0.8, "unstable")):
        c = string_certificate(P([0.0, 1.0]), P([k]), P([k]), P([0.0]), tau)
        assert c.verdict == verdict, (tau, c)
        if verdict == "unstable":
            s = 1j * c.witness
            assert abs(k / (s + k * np.exp(-s * tau))) > 1.0


def test_certified_verdicts_agree_with_a_dense_grid_on_consensus_platoons():
    """Where the test proves |G| <= 1 no grid point exceeds it; where it disproves, its witness does."""
    rng = np.random.default_rng(7)
    links = build_links("lpf", 5)
    lag = np.full(5, 0.5)
    omega = np.linspace(1e-4, 60.0, 200_000)
    seen = set()
    for _ in range(12):
        gains = rng.uniform([0.2, 0.3, 0.0], [3.0, 6.0, 3.0])
        tau = float(rng.uniform(0.0, 0.3))
        form = consensus_form(links, lag, gains)
        if delay_margin(form)["value"] <= tau:
            continue
        check = string_check(form, tau)
        polys = form.polynomials(2)
        grid_peak = _gain(*polys, tau, omega).max()
        seen.add(check["verdict"])
        if check["verdict"] == "stable":
            assert grid_peak <= 1.0 + 1e-6
        elif check["verdict"] == "unstable":
            w = check["per_follower"][0]["witness"]
            assert _gain(*polys, tau, np.array([w]))[0] > 1.0
    assert seen >= {"stable", "unstable"}
