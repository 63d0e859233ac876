"""Statistical and structural properties of the channel models."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from platoonlab.core.rng import run_keys
from platoonlab.network.channel import LinkChannel, LinkChannelParams
from tests.helpers import run, scenario


def channel(p, r, loss_good, loss_bad, n_links=4, runs=2):
    z = np.zeros(n_links)
    params = LinkChannelParams(p=z + p, r=z + r, loss_good=z + loss_good, loss_bad=z + loss_bad,
                               latency_low=z, latency_high=z)
    return LinkChannel(params, np.arange(n_links), run_keys(11, runs), 0.01, "test")


def losses(ch, n):
    return np.array([~ch.transmit(0.0)[0] for _ in range(n)])  # (n, B, W)


@settings(max_examples=15, deadline=None)
@given(p=st.floats(0.05, 0.95), loss_good=st.floats(0.0, 0.3), loss_bad=st.floats(0.5, 1.0))
def test_gilbert_elliott_with_p_plus_r_one_is_bernoulli(p, loss_good, loss_bad):
    n = 4000
    lost = losses(channel(p, 1.0 - p, loss_good, loss_bad), n).reshape(n, -1).astype(float)
    rate = p * loss_bad + (1 - p) * loss_good
    samples = lost.size
    # Mean within 5 standard errors of the Bernoulli rate.
    assert abs(lost.mean() - rate) < 5 * np.sqrt(rate * (1 - rate) / samples) + 1e-9
    # Independence: lag-1 correlation within 5 standard errors of 0 (1/sqrt(n) per link).
    x = lost - lost.mean(axis=0)
    denom = np.sqrt((x[1:] ** 2).sum(axis=0) * (x[:-1] ** 2).sum(axis=0))
    corr = np.where(denom > 0, (x[1:] * x[:-1]).sum(axis=0) / np.where(denom > 0, denom, 1), 0.0)
    assert np.all(np.abs(corr) < 5 / np.sqrt(n))


def test_gilbert_elliott_bursts_are_correlated_and_have_the_stationary_rate():
    p, r = 0.05, 0.25
    n = 20000
    lost = losses(channel(p, r, 0.0, 1.0), n).reshape(n, -1).astype(float)
    rate = p / (p + r)
    assert abs(lost.mean() - rate) < 0.01
    # P(loss | previous lost) = 1 - r for a pure burst channel.
    prev, nxt = lost[:-1], lost[1:]
    assert abs(nxt[prev == 1].mean() - (1 - r)) < 0.02


def test_zero_loss_probability_equals_the_ideal_channel():
    ideal = run(scenario(**{"network.loss": {"type": "none"}, "runs": 2}))
    for loss in ({"type": "bernoulli", "p": 0.0}, {"type": "gilbert-elliott", "p": 0.3, "r": 0.2,
                                                    "loss_good": 0.0, "loss_bad": 0.0}):
        other = run(scenario(**{"network.loss": loss, "runs": 2}))
        np.testing.assert_array_equal(other.position, ideal.position)
        np.testing.assert_array_equal(other.age, ideal.age)


def test_losses_only_make_information_older():
    base = scenario(**{"network.latency": {"type": "constant", "value": 0.02}, "simulation.duration": 20.0})
    ideal = run(base)
    lossy = run(scenario(**{"network.latency": {"type": "constant", "value": 0.02}, "simulation.duration": 20.0,
                            "network.loss": {"type": "bernoulli", "p": 0.3}}))
    assert np.all(lossy.age >= ideal.age - 1e-12)
    assert lossy.age.mean() > ideal.age.mean() + 0.02
