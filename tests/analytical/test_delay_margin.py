"""The empirical delay margin against the exact margin of the characteristic equation."""

import pytest

from platoonlab.run.delay_margin import converges, empirical_delay_margin
from tests.helpers import exact_delay_margin, scenario
from platoonlab.scenario.load import LoadedScenario, validate

T = 0.5
GAINS = (1.0, 2.0, 0.5)


def exact_margin(k: float) -> float:
    return exact_delay_margin(k, GAINS, T)


def loaded():
    data = scenario(**{"controller": {"type": "linear-consensus", "gains": list(GAINS)}})
    return LoadedScenario(validate(data, "test"), "test", None)


@pytest.mark.slow
def test_empirical_margin_brackets_the_exact_one():
    # L-P-F, identical vehicles: followers 2.. hear two links, their loop
    # s^2 (T s + 1) + 2 p(s) e^{-s tau} sets the margin (exact: 0.409 s).
    exact = min(exact_margin(1.0), exact_margin(2.0))
    assert exact == pytest.approx(0.409, abs=0.001)
    empirical = empirical_delay_margin(loaded(), "constant", high=1.0, resolution=0.01)
    assert exact - 0.03 <= empirical <= exact + 0.01  # never (materially) above the exact margin


def test_a_delay_past_the_margin_is_seen_as_unstable_and_below_it_as_stable():
    assert converges(loaded(), 0.3, "constant", duration=150.0)
    assert not converges(loaded(), 0.5, "constant", duration=150.0)
    assert converges(loaded(), 0.0, "constant", duration=60.0)


def sampled_data_margin(loop) -> float:  # a 1 ms scan, independent of analysis/exact_margin.py
    """Largest sampling period h with x(t) held from x(k h): x((k+1) h) = (e^{A0 h} +
    int_0^h e^{A0 s} ds A_d) x(k h) has spectral radius < 1 (scanned at 1 ms)."""
    import numpy as np
    from scipy.linalg import expm

    A0, Ad = loop.A0, sum(t.matrix for t in loop.terms)
    n = A0.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:] = A0, Ad
    for h in np.arange(0.001, 2.0, 0.001):
        E = expm(M * h)
        if np.abs(np.linalg.eigvals(E[:n, :n] + E[:n, n:])).max() >= 1.0:
            return float(h - 0.001)
    return 2.0


def test_sampled_and_held_information_matches_the_sampled_data_margin():
    # tau(t) = t mod h reads x at the last sampling instant kh (own and neighbour alike):
    # the platoon is then a sampled-data system with an exact discrete-time margin. The
    # reference certificate without a rate bound (the sawtooth's rate is 1) stays below it.
    from platoonlab.analysis.certificates import largest_certified_delay, reference_stability
    from tests.analytical.test_certificates import lpf

    exact = sampled_data_margin(lpf(4))
    assert exact == pytest.approx(0.906, abs=0.002)  # 2.2x the constant-delay margin 0.409 s
    sawtooth = empirical_delay_margin(loaded(), "sawtooth", high=1.0, resolution=0.005, duration=100.0)
    assert abs(sawtooth - exact) <= 0.02  # the simulation quantizes the hold instants to dt = 0.01 s
    assert largest_certified_delay(reference_stability, lpf(4), None, high=1.0).value <= exact


def test_sawtooth_law_is_the_age_of_sampled_data():
    import numpy as np

    from platoonlab.network.prescribed import PrescribedDelays, SawtoothDelay
    from platoonlab.network.topology import Links, adjacency
    from platoonlab.core.rng import run_keys

    links = Links.from_adjacency(adjacency("pf", 2))
    delays = PrescribedDelays([SawtoothDelay(0.05, 0.25)], links, run_keys(0, 1), 0.01, 100)
    tau = delays.table[:, 0]
    np.testing.assert_allclose(tau[[0, 10, 19, 20, 21, 40]], [0.05, 0.15, 0.24, 0.05, 0.06, 0.05], atol=1e-9)


# Exact margins (analysis/exact_margin.py), checked against closed forms and independent root finders.

def _loop(topology: str, vehicles: int, gains=(1.0, 4.0, 2.0), lag=0.5):
    import numpy as np

    from platoonlab.analysis.closed_loop import consensus_closed_loop
    from platoonlab.network.topology import Links, adjacency

    lags = np.full(vehicles, lag) if np.isscalar(lag) else np.asarray(lag)
    return consensus_closed_loop(Links.from_adjacency(adjacency(topology, vehicles)), lags, gains, "single")


@pytest.mark.parametrize("lam, kp, kv", [(1.0, 1.0, 2.0), (2.0, 0.5, 1.0), (0.3, 2.0, 0.7)])
def test_double_integrator_mode_matches_its_closed_form(lam, kp, kv):
    # s^2 + lam (kp + kv s) e^{-s tau}: |s^2| = lam |kp + j kv w| gives
    # w^2 = (lam^2 kv^2 + sqrt(lam^4 kv^4 + 4 lam^2 kp^2)) / 2 and e^{-j w tau} = w^2 / (lam (kp + j kv w))
    # = e^{-j atan2(kv w, kp)}, so tau = atan2(kv w, kp) / w (Routh: stable at tau = 0 for kp, kv > 0).
    import numpy as np

    from platoonlab.analysis.closed_loop import ClosedLoop, DelayTerm
    from platoonlab.analysis.exact_margin import crossing_margin, scalar_mode_margin

    w = np.sqrt((lam**2 * kv**2 + np.sqrt(lam**4 * kv**4 + 4 * lam**2 * kp**2)) / 2)
    expected = np.arctan2(kv * w, kp) / w
    A, G = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [kp, kv]])
    closed = scalar_mode_margin(A, G, -lam)  # det(sI - A + lam G) = s^2 + lam (kv s + kp)
    assert closed.value == pytest.approx(expected, rel=1e-10) and closed.frequency == pytest.approx(w, rel=1e-10)
    loop = ClosedLoop(A, (DelayTerm(-lam * G, "leader", (0,)),), np.zeros((2, 1)))
    assert crossing_margin(loop).value == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("a", [0.5, 1.0, 5.0])
def test_scalar_delay_equation_margin_is_pi_over_2a(a):
    import numpy as np

    from platoonlab.analysis.exact_margin import exact_delay_margin
    from tests.analytical.test_certificates import scalar

    margin = exact_delay_margin(scalar(a))
    assert margin.value == pytest.approx(np.pi / (2 * a), rel=1e-10)
    assert margin.details["root_count_check_passed"]


@pytest.mark.parametrize("topology, lams", [("pf", (1.0,)), ("lpf", (1.0, 2.0))])
def test_identical_platoon_margin_is_the_smallest_one_link_margin(topology, lams):
    # 12 vehicles, repeated roots (a Jordan block of size 11 for P-F): the per-eigenvalue margin
    # equals the one-link equation s^2 (T s + 1) + lam p(s) e^{-s tau} solved by brentq (tests/helpers.py).
    from platoonlab.analysis.exact_margin import exact_delay_margin

    margin = exact_delay_margin(_loop(topology, 12))
    expected = min(exact_delay_margin_helper(lam) for lam in lams)
    assert margin.value == pytest.approx(expected, abs=1e-7)
    assert margin.details["decomposition"] == "triangular" and margin.details["root_count_check_passed"]
    if topology == "pf":
        assert margin.value == pytest.approx(0.3997, abs=1e-4)  # the number (collocation: 0.37)


def exact_delay_margin_helper(lam: float) -> float:
    return exact_delay_margin(lam, (1.0, 4.0, 2.0), 0.5)


def test_collocation_underestimates_where_roots_repeat_and_the_exact_margin_does_not():
    from platoonlab.analysis.exact_margin import exact_delay_margin as exact
    from platoonlab.analysis.spectrum import rightmost_real_part

    loop = _loop("pf", 12)
    true = exact(loop).value
    assert rightmost_real_part(loop, 0.385) > 0 > rightmost_real_part(loop, 0.30)  # collocation: unstable at 0.385
    assert 0.385 < true  # ... where the loop is stable (the simulation below agrees)


def _pf12_envelope(tau: float):
    """max_i |spacing error| of 12 vehicles on P-F (fixed gains (1, 4, 2)), every link delayed tau,
    follower 1 displaced 1e-9 m: the 11-fold cascade amplifies a displacement by up to ~1e12 near
    the margin before it decays (non-normal), so it starts tiny to stay far from any limit."""
    import numpy as np

    from platoonlab.run.delay_margin import prescribed_variant
    from platoonlab.engine import simulate
    from platoonlab.core.rng import run_keys
    from platoonlab.scenario.build import build_model

    data = scenario(**{"controller": {"type": "linear-consensus", "gains": [1.0, 4.0, 2.0]},
                       "topology": {"type": "pf"}, "platoon.followers": 11})
    variant = prescribed_variant(LoadedScenario(validate(data, "test"), "test", None),
                                 {"type": "constant", "value": tau}, duration=800.0)
    spec = variant.scenario.model_dump(mode="json", exclude_none=True)
    spec["platoon"]["initial"] = {"position_error": [1e-9] + [0.0] * 10}
    model = build_model(LoadedScenario(validate(spec, "test"), "test", None))
    return np.abs(simulate(model, run_keys(0, 1)).spacing_error[:, 0]).max(axis=1)


def test_simulation_decays_below_and_grows_above_the_exact_pf_margin():
    # Exact 0.3997 s; collocation (M = 24) puts the margin near 0.37 s and calls 0.385 s unstable
    # (test above). The platoon engine at 0.385 s: the transient peaks and decays, >= 10x by the end;
    # at 0.41 s it grows by 1e19 and does not come back (the engine's limits cap it there).
    below, above = _pf12_envelope(0.385), _pf12_envelope(0.41)
    half = below[below.size // 2:]
    assert below[-1] < 0.1 * below.max() and half[-1] < 0.2 * half[0]
    assert above.max() > 1e10 and above[above.size // 2:].min() > 1e-3 * above.max()


def test_heterogeneous_crossing_search_agrees_with_collocation_and_counts_roots():
    # Distinct lags: simple roots, where collocation is accurate; the crossing search's answer is
    # confirmed by the argument principle (no root in Re s > 0 just below, two just above).
    import numpy as np

    from platoonlab.analysis.exact_margin import crossing_margin, exact_delay_margin, unstable_root_count
    from platoonlab.analysis.spectrum import rightmost_real_part

    loop = _loop("pf", 5, lag=np.array([0.5, 0.4, 0.6, 0.35, 0.55]))
    margin = exact_delay_margin(loop)
    assert margin.method == "crossing search" and margin.details["root_count_check_passed"]
    assert rightmost_real_part(loop, 0.995 * margin.value) < 0 < rightmost_real_part(loop, 1.005 * margin.value)
    assert unstable_root_count(loop, 0.9 * margin.value) == 0
    for factor in (1.01, 1.1, 1.5):  # the argument principle's count = collocation's (simple roots here)
        tau = factor * margin.value
        assert unstable_root_count(loop, tau) == _collocated_unstable(loop, tau) > 0
    # P-F is a cascade: the margin is the smallest one-vehicle margin, each its own lag.
    singles = [crossing_margin(_loop("pf", 2, lag=np.array([0.5, T_i]))).value for T_i in (0.4, 0.6, 0.35, 0.55)]
    assert margin.value == pytest.approx(min(singles), rel=1e-8)


def _collocated_unstable(loop, tau: float, M: int = 24) -> int:
    import numpy as np

    from platoonlab.analysis.spectrum import chebyshev_derivative

    n = loop.size
    A_d = sum(t.matrix for t in loop.terms)
    D, _ = chebyshev_derivative(M)
    G = np.kron((2.0 / tau) * D, np.eye(n))
    G[:n, :] = 0.0
    G[:n, :n], G[:n, M * n:] = loop.A0, A_d
    return int(np.sum(np.linalg.eigvals(G).real > 1e-9))


def test_modal_form_reproduces_the_coupling_and_its_triangular_order():
    import numpy as np

    from platoonlab.analysis.modal import modal_form

    loop = _loop("lpf", 6)
    form = modal_form(loop)
    np.testing.assert_allclose(np.kron(form.M, form.G), loop.terms[0].matrix, atol=1e-14)
    np.testing.assert_allclose(form.U @ form.S @ form.U.T, form.M, atol=1e-14)
    assert np.allclose(np.tril(form.S, -1), 0)
    # -M is the pinned Laplacian of L-P-F: 1 for follower 1, 2 for the others, -1 below the diagonal.
    np.testing.assert_allclose(np.diag(-form.M), [1, 2, 2, 2, 2])
    assert modal_form(_loop("lpf", 6, lag=np.array([0.5, 0.5, 0.4, 0.5, 0.5, 0.5]))) is None


def test_sampled_data_margin_of_the_test_loop():
    from platoonlab.analysis.exact_margin import sampled_data_margin as bisected
    from tests.analytical.test_certificates import lpf

    # 0.906 s: the independent 1 ms scan of test_sampled_and_held_information_matches_the_sampled_data_margin
    assert bisected(lpf(4)).value == pytest.approx(0.906, abs=1.5e-3)
