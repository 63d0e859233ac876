"""Yan et al. 2020, Section 5.1 without delays: constraints hold, the platoon converges."""

import warnings

import numpy as np
import pytest

from platoonlab.control.dmpc.simulate import paper_example

TOL = 1e-6  # interior-point solver tolerance on the constraints


@pytest.fixture(scope="module")
def run():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return paper_example(steps=50, jerk_per_step=True)


def test_every_applied_input_state_and_jerk_satisfies_the_constraints(run):
    u, x = run.inputs[:, 1:], run.states[:, 1:]
    assert run.fallbacks == 0 and set(np.unique(run.mode)) <= {0, 1}
    assert u.min() >= -25 - TOL and u.max() <= 25 + TOL
    assert x[..., 1].min() >= 0 - TOL and x[..., 1].max() <= 8 + TOL
    assert x[..., 2].min() >= -6 - TOL and x[..., 2].max() <= 6 + TOL
    delta_a = np.diff(x[..., 2], axis=0)
    assert delta_a.min() >= -3 - TOL and delta_a.max() <= 3 + TOL
    assert np.abs(u).max() > 10  # the bounds were actually approached


def test_positions_converge_in_about_the_papers_time(run):
    # The paper reports ~3.6 s for the positions; here they are within 5 cm by 3.8 s.
    e = np.abs(run.states[:, 1:, 0] - run.desired[:, 1:, 0])
    assert e[0].max() >= 2.0  # the paper starts followers 1-4 two metres off their slots
    settled = run.time[np.flatnonzero(e.max(axis=1) >= 0.05)[-1] + 1]
    assert 3.0 <= settled <= 4.5
    # Dual mode: once a follower enters its terminal set, the terminal law keeps it there.
    assert (run.mode == 1).any()
    for i in range(run.mode.shape[1]):
        inside = np.flatnonzero(run.mode[:, i] == 1)
        if inside.size:
            assert (run.mode[inside[0]:, i] == 1).all()


def test_a_per_second_jerk_bound_makes_the_papers_start_infeasible():
    # Read as (a(k+1) - a(k)) / T <= 3 m/s^3 the bound cannot be met from the paper's
    # initial states within N = 20 steps: Problem 1 fails and the fallback is used.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        strict = paper_example(steps=5, jerk_per_step=False)
    assert strict.fallbacks > 0
