"""Yan et al. 2020, Section 5.1 without delays, as a platoon scenario: constraints hold, the
platoon converges, the dual mode of Algorithm 1."""

import numpy as np
import pytest

from platoonlab.control.dmpc.controller import SOLVED, TERMINAL
from tests.dmpc.helpers import NO_DELAY, errors, instants, run

TOL = 1e-9  # the fast solver meets the constraints to rounding


@pytest.fixture(scope="module")
def free():
    return run("dmpc-paper", NO_DELAY, "simulation.duration=5.0")


def test_every_applied_input_state_and_jerk_satisfies_the_constraints(free):
    _, res, rec = free
    u, x = res.control[:, 0, 1:], res.states[:, 0, 1:]
    assert rec["dmpc_relaxed"][-1, 0, 1:].sum() == rec["dmpc_shifted"][-1, 0, 1:].sum() == 0
    assert rec["dmpc_terminal_law"][-1, 0, 1:].sum() == 0
    assert set(np.unique(rec["dmpc_mode"][:, 0, 1:])) <= {SOLVED, TERMINAL}
    assert u.min() >= -25 - TOL and u.max() <= 25 + TOL
    assert x[..., 1].min() >= 0 - TOL and x[..., 1].max() <= 8 + TOL
    assert x[..., 2].min() >= -6 - TOL and x[..., 2].max() <= 6 + TOL
    delta_a = np.diff(x[..., 2], axis=0)
    assert delta_a.min() >= -3 - TOL and delta_a.max() <= 3 + TOL
    assert np.abs(u).max() > 10  # the bounds were actually approached


def test_without_delays_the_followers_optimize_every_period(free):
    _, res, rec = free
    assert instants(rec).tolist() == list(range(res.time.size))  # n_k = 0: k_{r+1} = k_r + 1
    n_k = rec["dmpc_n_k"][:, 0, 1]
    assert (n_k[1:] == 0).all() and np.isnan(n_k[0])


def test_positions_converge_in_about_the_papers_time(free):
    _, res, rec = free
    # The paper reports ~3.6 s for the positions; here they are within 5 cm by 3.8 s.
    e = np.abs(errors(res)[..., 0])
    assert e[0].max() >= 2.0  # the paper starts followers 1-4 two metres off their slots
    settled = res.time[np.flatnonzero(e.max(axis=1) >= 0.05)[-1] + 1]
    assert 3.0 <= settled <= 4.5
    # Dual mode: once a follower enters its terminal set, the terminal law keeps it there.
    mode = rec["dmpc_mode"][:, 0, 1:]
    assert (mode == TERMINAL).any()
    for i in range(mode.shape[1]):
        inside = np.flatnonzero(mode[:, i] == TERMINAL)
        if inside.size:
            assert (mode[inside[0]:, i] == TERMINAL).all()


def test_a_per_second_jerk_bound_makes_the_papers_start_infeasible():
    # Read as (a(k+1) - a(k)) / T <= 3 m/s^3 the bound cannot be met from the paper's
    # initial states within N = 20 steps: Problem 1 fails and the fallback is used.
    _, _, rec = run("dmpc-paper", NO_DELAY, "simulation.duration=0.5", "controller.jerk_per_step=false")
    fallbacks = sum(rec[name][-1, 0, 1:].sum() for name in ("dmpc_relaxed", "dmpc_shifted", "dmpc_terminal_law"))
    assert fallbacks > 0
