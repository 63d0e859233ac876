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
