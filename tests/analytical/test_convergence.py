"""Closed-loop behaviour the seed's Theorem 1 promises, checked numerically."""

import numpy as np
import pytest

from tests.helpers import run, scenario

INITIAL = {"position_error": [1.5, -1.0, 0.5], "speed_error": [-1.0, 0.5, 0.8]}


def final_window(x, time, seconds):
    return x[time >= time[-1] - seconds]


def test_delay_free_platoon_reaches_zero_spacing_and_speed_error():
    data = scenario(**{"platoon.initial": INITIAL, "simulation.duration": 60.0,
                       "network": {"type": "prescribed", "delay": {"type": "constant", "value": 0.0}},
                       "controller": {"type": "linear-consensus", "gains": [1.0, 2.0, 0.5]}})
    res = run(data)
    e = res.spacing_error[:, 0]
    dv = res.speed[:, 0, 1:] - res.speed[:, 0, :1]
    assert np.abs(e[0]).max() > 0.4  # it really starts away from formation
    # Linear, delay-free, every closed-loop pole has Re <= -0.3 1/s here (checked below):
    # after 60 s the errors are below 1.5 m * exp(-0.3 * 60) ~ 2e-8 m.
    assert np.abs(e[-1]).max() < 1e-6
    assert np.abs(dv[-1]).max() < 1e-6


def test_delay_free_closed_loop_poles_used_above():
    # Error dynamics of 3 followers under L-P-F, gains k = (1, 2, 0.5), T = 0.5 s:
    # T e_i''' + e_i'' = -sum_j k^T (e_i - e_j) (e_0 = 0): x' = (I (x) A - L (x) B k^T) x.
    T, k = 0.5, np.array([1.0, 2.0, 0.5])
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / T]])
    B = np.array([[0], [0], [1 / T]])
    lap = np.array([[1, 0, 0], [-1, 2, 0], [0, -1, 2]], dtype=float)  # rows: 1<-0; 2<-0,1; 3<-0,2
    closed = np.kron(np.eye(3), A) - np.kron(lap, B @ k[None])
    assert np.linalg.eigvals(closed).real.max() < -0.3


@pytest.mark.parametrize("loss", [{"type": "bernoulli", "p": 0.2},
                                  {"type": "gilbert-elliott", "p": 0.05, "r": 0.25}])
def test_adaptive_platoon_converges_and_gains_settle_under_delays_and_losses(loss):
    data = scenario(**{"platoon.initial": INITIAL, "simulation.duration": 120.0, "runs": 2,
                       "network.latency": {"type": "uniform", "low": 0.01, "high": 0.15}, "network.loss": loss,
                       "controller.zeta": [0.05, 0.05, 0.05]})
    res = run(data)
    e, t = res.spacing_error, res.time
    assert np.abs(e[0]).max() > 0.4
    # Errors decay to zero (tolerance: 1e-4 m, far below any physical meaning, and
    # ~1e4 times smaller than the initial errors).
    assert np.abs(final_window(e, t, 10.0)).max() < 1e-4
    gains = res.gains  # (R, B, E, 3)
    # Gains never decrease (their rates are squares) and grew from the initial values.
    assert np.all(np.diff(gains, axis=0) >= 0)
    assert np.all(gains[-1] >= gains[0])
    assert (gains[-1] - gains[0]).max() > 1e-3
    # ... and settle: over the last 40 s they move by < 1e-6 of what they moved overall.
    moved = gains[-1] - gains[0]
    late = gains[-1] - gains[np.searchsorted(t, t[-1] - 40.0)]
    assert np.all(late <= 1e-6 * moved.max())
