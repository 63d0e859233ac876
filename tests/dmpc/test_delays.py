"""Yan et al. 2020 with the delay sequence (34): the waiting mechanism (Algorithm 1, Figure 1),
constraints, Theorem 2, the delay bound of Assumption 4."""

import warnings

import numpy as np
import pytest

from platoonlab.control.dmpc.delays import ChannelDelays, SequenceDelays, delay_steps
from platoonlab.control.dmpc.simulate import PAPER_DELAYS, SOLVED, STORED, paper_example
from platoonlab.core.errors import InputError

TOL = 1e-9  # the fast solver meets the constraints to rounding


@pytest.fixture(scope="module")
def delayed():
    return paper_example(steps=200, jerk_per_step=True, delays=SequenceDelays(PAPER_DELAYS, 0.1, 20))


@pytest.fixture(scope="module")
def free():
    return paper_example(steps=200, jerk_per_step=True)


def test_the_papers_sequence_gives_rounds_that_fill_the_20_s():
    steps = SequenceDelays(PAPER_DELAYS, 0.1, 20).steps
    assert steps == [13, 10, 17, 11, 9, 15, 16, 12, 19, 9, 14, 18, 11, 12]  # ceil(tau / T), robust to 1.3/0.1
    assert sum(1 + n for n in steps) == 200  # 14 rounds of 1 + n_k steps = 20 s at T = 0.1 s
    assert max(steps) == 20 - 1  # 1.9 s = (N - 1) T: the bound of Assumption 4, reached
    assert delay_steps(0.0, 0.1) == 0 and delay_steps(0.1000001, 0.1) == 2


def test_optimizations_happen_at_k_plus_1_plus_n_k(delayed):
    ks = [k for k, _, _ in delayed.rounds]
    ns = [n for _, n, _ in delayed.rounds]
    assert ks[0] == 0 and all(b == a + 1 + n for a, b, n in zip(ks, ks[1:], ns))
    assert ns == SequenceDelays(PAPER_DELAYS, 0.1, 20).steps
    # Between the instants no follower solves.
    solved_at = set(np.flatnonzero(np.isfinite(delayed.solve_time).any(axis=1)))
    assert solved_at <= set(ks) and len(solved_at) >= 3


def test_during_the_wait_the_stored_plan_is_applied(delayed):
    checked = 0
    for k, n, _ in delayed.rounds:
        for i in range(1, 6):
            plan = delayed.plans.get((k, i))
            if plan is None:
                continue
            np.testing.assert_array_equal(delayed.inputs[k:k + n + 1, i], plan[:n + 1])  # u*(k + p | k), p = 0..n_k
            assert delayed.mode[k, i - 1] == SOLVED and (delayed.mode[k + 1:k + n + 1, i - 1] == STORED).all()
            checked += n
    assert checked >= 100  # the wait was exercised (n_k = 13, 10, 17 in the first rounds)


def test_every_applied_input_state_and_jerk_satisfies_the_constraints(delayed):
    u, x = delayed.inputs[:, 1:], delayed.states[:, 1:]
    assert delayed.fallbacks == 0
    assert u.min() >= -25 - TOL and u.max() <= 25 + TOL
    assert x[..., 1].min() >= 0 - TOL and x[..., 1].max() <= 8 + TOL
    assert x[..., 2].min() >= -6 - TOL and x[..., 2].max() <= 6 + TOL
    delta_a = np.diff(x[..., 2], axis=0)
    assert delta_a.min() >= -3 - TOL and delta_a.max() <= 3 + TOL
    assert np.abs(u).max() > 20 and np.abs(x[..., 2]).max() > 5.9  # bounds approached, not vacuous
    # and the platoon converges (Fig. 2-4): within 5 cm, 5 cm/s, 5 cm/s^2 by 4 s
    err = np.abs(delayed.states[:, 1:] - delayed.desired[:, 1:])
    assert err[delayed.time >= 4.0].max() < 0.05
    assert err[-1].max() < 1e-6


@pytest.mark.parametrize("which", ["free", "delayed"])
def test_theorem_2_the_sum_of_optimal_costs_decreases(which, request):
    """Theorem 2: outside the terminal sets, sum_i J*_i(k + 1 + n_k) < sum_i J*_i(k). Checked
    between consecutive optimization instants over the followers that solved at both (a
    follower that entered its terminal set leaves the sum)."""
    run = request.getfixturevalue(which)
    ks = [k for k, _, _ in run.rounds]
    J = run.cost[ks]
    pairs = 0
    for r in range(len(ks) - 1):
        both = np.isfinite(J[r]) & np.isfinite(J[r + 1])
        if both.any():
            assert J[r + 1][both].sum() < J[r][both].sum(), ks[r]
            pairs += 1
    assert pairs >= (30 if which == "free" else 2)
    # The theorem's condition M_i > a_ji sum_j N_j: M = I, a = 0.01, N = 0.1 I, one successor each.
    assert 1.0 > 0.01 * 0.1


def test_delays_beyond_the_bound_are_refused():
    SequenceDelays([1.9], 0.1, 20)  # (N - 1) T itself is allowed
    with pytest.raises(InputError) as err:
        SequenceDelays([1.0, 2.0], 0.1, 20)
    assert err.value.field == "delays.sequence[1]" and "(N - 1) T" in str(err.value)
    with pytest.raises(InputError) as err:
        ChannelDelays([(1, 0)], 0.1, 20, 0.01, 1.95, 0.0)
    assert err.value.field == "delays.latency.high"


def test_channel_delays_first_delivery_and_stale_links():
    links = [(1, 0), (2, 0), (2, 1)]
    fixed = ChannelDelays(links, 0.1, 20, 0.25, 0.25, 0.0)
    assert all(fixed.round(r) == (3, frozenset()) for r in range(5))  # ceil(0.25 / 0.1) on every link
    lossy = ChannelDelays(links, 0.1, 5, 0.0, 0.1, 0.8, seed=3)
    rounds = [lossy.round(r) for r in range(200)]
    assert all(0 <= n <= 4 for n, _ in rounds)  # capped at N - 1
    stale = [s for _, s in rounds if s]
    assert stale and all(n == 4 for n, s in rounds if s)  # undelivered by the deadline: stale
    # without losses the wait is the largest latency in steps
    plain = ChannelDelays(links, 0.1, 20, 0.0, 0.3, 0.0, seed=1)
    assert max(plain.round(r)[0] for r in range(50)) <= 3


def test_stale_neighbour_information_keeps_the_constraints():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        links = [(i, j) for i, nb in {1: [], 2: [1], 3: [2], 4: [3], 5: [4]}.items() for j in [0, *nb]]
        run = paper_example(steps=80, jerk_per_step=True, delays=ChannelDelays(links, 0.1, 20, 0.0, 0.5, 0.9, seed=2))
    assert sum(len(s) for _, _, s in run.rounds) > 0
    x = run.states[:, 1:]
    assert run.inputs[:, 1:].max() <= 25 + TOL and x[..., 1].min() >= -TOL and x[..., 1].max() <= 8 + TOL
    assert np.abs(np.diff(x[..., 2], axis=0)).max() <= 3 + TOL
