"""The empirical delay margin against the exact margin of the characteristic equation."""

import pytest

from platoonlab.analysis.delay_margin import converges, empirical_delay_margin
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


def sampled_data_margin(loop) -> float:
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
