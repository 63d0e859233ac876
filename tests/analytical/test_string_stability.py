"""Frequency-domain string stability against the closed form and against simulation."""

import numpy as np
import pytest

from platoonlab.analysis.string_stability import peak_gains, spacing_error_response
from platoonlab.network.topology import adjacency
from tests.helpers import run, scenario

T, TAU = 0.5, 0.15


def predecessor_transfer(gains, w):
    rho, beta, gamma = gains
    s = 1j * w
    p = rho + beta * s + gamma * s * s
    return p * np.exp(-s * TAU) / (s * s * (T * s + 1) + p * np.exp(-s * TAU))


@pytest.mark.parametrize("gains", [(1.0, 2.0, 0.5), (1.0, 4.0, 2.0)])
def test_pf_spacing_errors_follow_the_predecessor_transfer(gains):
    n = 6
    w = np.logspace(-2, 1.5, 600)
    e = spacing_error_response(adjacency("pf", n), np.full(n, T), np.array(gains), TAU, w)
    G = np.abs(predecessor_transfer(gains, w))
    np.testing.assert_allclose(e[:, 1:] / e[:, :-1], G[:, None] * np.ones((1, n - 2)), rtol=1e-9)
    np.testing.assert_allclose(e[:, 0], np.abs(1 - predecessor_transfer(gains, w)), rtol=1e-9)


def test_peaks_quoted_in_the_library_notes():
    # lpf-trapezoid's notes: with a 0.15 s delay (1, 2, 0.5) peaks at 1.489, (1, 4, 2) at 1.074.
    n = 3
    for gains, peak in (((1.0, 2.0, 0.5), 1.489), ((1.0, 4.0, 2.0), 1.074)):
        e = spacing_error_response(adjacency("pf", n), np.full(n, T), np.array(gains), TAU,
                                   np.logspace(-3, 1.5, 20000))
        assert (e[:, 1] / e[:, 0]).max() == pytest.approx(peak, abs=0.002)


def test_simulated_steady_oscillation_matches_the_frequency_response():
    # A small sinusoidal leader at w0: each P-F follower's spacing error settles to
    # |E_i(j w0)| times the leader's position amplitude.
    w0, amp_v = 0.8, 0.05  # speed amplitude [m/s] -> position amplitude amp_v / w0
    data = scenario(**{"topology": {"type": "pf"}, "simulation.duration": 120.0,
                       "leader": {"type": "sinusoid", "mean": 20.0, "amplitude": amp_v,
                                  "frequency": w0 / (2 * np.pi), "command": "track-speed"},
                       "network": {"type": "prescribed", "delay": {"type": "constant", "value": TAU}},
                       "controller": {"type": "linear-consensus", "gains": [1.0, 2.0, 0.5]}})
    res = run(data)
    late = res.time > 80.0
    simulated = np.abs(res.spacing_error[late, 0]).max(axis=0)
    x0 = res.position[late, 0, 0] - 20.0 * res.time[late]
    leader_amp = (x0.max() - x0.min()) / 2  # the leader's actual position oscillation
    predicted = spacing_error_response(adjacency("pf", 4), np.full(4, T), np.array([1.0, 2.0, 0.5]), TAU,
                                       np.array([w0]))[0] * leader_amp
    np.testing.assert_allclose(simulated, predicted, rtol=0.03)  # dt = 0.01 s ZOH vs continuous


def test_lpf_with_identical_vehicles_has_no_spacing_error_beyond_the_first():
    peaks = peak_gains(adjacency("lpf", 5), np.full(5, T), np.array([1.0, 4.0, 2.0]), TAU)
    assert peaks[0] > 1.0 and np.all(peaks[1:] < 1e-12)
