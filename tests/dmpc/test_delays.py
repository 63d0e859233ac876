"""Yan et al. 2020 with communication delays: the waiting mechanism (Algorithm 1, Figure 1)
driven by the information ages the network delivers, the delay sequence (34), Theorem 2."""

import numpy as np
import pytest

from platoonlab.control.dmpc.controller import SOLVED, STORED
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.network.prescribed import StopAndWaitDelay
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
from tests.dmpc.helpers import NO_DELAY, errors, instants, run

TOL = 1e-9
PAPER_STEPS = [13, 10, 17, 11, 9, 15, 16, 12, 19, 9, 14, 18, 11, 12]  # ceil(tau / T) of (34), T = 0.1 s


@pytest.fixture(scope="module")
def delayed():
    """dmpc-paper (delays (34)) with the solutions of every solve, in order."""
    loaded = load("dmpc-paper")
    model = build_model(loaded)
    solutions = []
    for i, problem in model.controller.problems.items():
        def recording(*data, _solve=problem.solve, _i=i):
            sol = _solve(*data)
            solutions.append((_i, None if sol is None else np.array(sol[0])))
            return sol
        problem.solve = recording
    result = simulate(model, run_keys(0, 1))
    return result, result.vehicle_records, solutions


@pytest.fixture(scope="module")
def free():
    return run("dmpc-paper", NO_DELAY)[1:]


def test_stop_and_wait_ages_by_hand():
    # interval 0.1 s, latencies 0.3 s, 0.1 s at dt = 0.1 s: sample 0 taken at step 1 arrives
    # at 4; sample 1 taken at 5 arrives at 6; sample 2 (0.3 s again) taken at 7 arrives at 10.
    tau = StopAndWaitDelay((0.3, 0.1), 0.1).table(12, 0.1)
    expected = [0, 1, 2, 3, 3, 4, 1, 2, 3, 4, 3, 4]  # steps
    np.testing.assert_allclose(tau, np.array(expected) * 0.1, atol=1e-12)


def test_the_papers_sequence_gives_its_rounds_which_fill_the_20_s(delayed):
    res, rec, _ = delayed
    n_k = rec["dmpc_n_k"][:, 0, 1]
    assert n_k[np.isfinite(n_k)].astype(int).tolist() == PAPER_STEPS
    ks = instants(rec)
    assert ks[0] == 0 and all(b == a + 1 + n for a, b, n in zip(ks, ks[1:], PAPER_STEPS))
    assert ks[-1] == 200 == sum(1 + n for n in PAPER_STEPS)  # 14 rounds of 1 + n_k steps = 20 s
    assert max(PAPER_STEPS) == 20 - 1  # 1.9 s = (N - 1) T: the bound of Assumption 4, reached
    # Between the instants no follower solves.
    solved_at = set(np.flatnonzero(np.isfinite(rec["dmpc_cost"][:, 0, 1:]).any(axis=1)))
    assert solved_at <= set(ks) and len(solved_at) >= 3


def test_during_the_wait_the_stored_plan_is_applied(delayed):
    res, rec, solutions = delayed
    cost, mode = rec["dmpc_cost"][:, 0], rec["dmpc_mode"][:, 0]
    ks = instants(rec)
    solved = iter(solutions)
    checked = 0
    for k, n in zip(ks, PAPER_STEPS):
        for i in range(1, 6):
            if mode[k, i] != SOLVED:
                continue
            j, plan = next(solved)
            assert j == i and np.isfinite(cost[k, i])
            # u*(k + p | k), p = 0..n_k, as the actuator applies it (saturated at +-25; the solver
            # meets the bound to ~1e-14)
            np.testing.assert_array_equal(res.control[k:k + n + 1, 0, i], np.clip(plan[:n + 1], -25.0, 25.0))
            assert (mode[k + 1:k + n + 1, i] == STORED).all()
            checked += n
    assert checked >= 100  # the wait was exercised (n_k = 13, 10, 17 in the first rounds)


def test_every_applied_input_state_and_jerk_satisfies_the_constraints(delayed):
    res, rec, _ = delayed
    u, x = res.control[:, 0, 1:], res.states[:, 0, 1:]
    assert sum(rec[name][-1, 0, 1:].sum() for name in ("dmpc_relaxed", "dmpc_shifted", "dmpc_terminal_law")) == 0
    assert u.min() >= -25 - TOL and u.max() <= 25 + TOL
    assert x[..., 1].min() >= 0 - TOL and x[..., 1].max() <= 8 + TOL
    assert x[..., 2].min() >= -6 - TOL and x[..., 2].max() <= 6 + TOL
    delta_a = np.diff(x[..., 2], axis=0)
    assert delta_a.min() >= -3 - TOL and delta_a.max() <= 3 + TOL
    assert np.abs(u).max() > 20 and np.abs(x[..., 2]).max() > 5.9  # bounds approached, not vacuous
    # and the platoon converges (Figs. 2-4): within 5 cm, 5 cm/s, 5 cm/s^2 by 4 s
    err = np.abs(errors(res))
    assert err[res.time >= 4.0].max() < 0.05
    assert err[-1].max() < 1e-6


@pytest.mark.parametrize("which", ["free", "delayed"])
def test_theorem_2_the_sum_of_optimal_costs_decreases(which, request):
    """Theorem 2: outside the terminal sets, sum_i J*_i(k + 1 + n_k) < sum_i J*_i(k). Checked
    between consecutive optimization instants over the followers that solved at both (a
    follower that entered its terminal set leaves the sum)."""
    res, rec = request.getfixturevalue(which)[:2]
    J = rec["dmpc_cost"][instants(rec), 0, 1:]
    pairs = 0
    for r in range(len(J) - 1):
        both = np.isfinite(J[r]) & np.isfinite(J[r + 1])
        if both.any():
            assert J[r + 1][both].sum() < J[r][both].sum(), r
            pairs += 1
    assert pairs >= (30 if which == "free" else 2)
    assert rec["dmpc_cost_increases"][-1, 0, 1] == 0  # the controller's own count agrees
    # The theorem's condition M_i > a_ji sum_j N_j: M = I, a = 0.01, N = 0.1 I, one successor each.
    assert 1.0 > 0.01 * 0.1


BEACONS = ['network={ type = "beacon", period = 0.1, phase = "aligned", latency = { type = "constant", value = 0.25 } }',
           "simulation.duration=3.0"]


def test_the_wait_follows_the_beacon_latency():
    # Beacons every step, 0.25 s latency: usable ceil(0.25 / 0.1) = 3 steps after generation.
    # x*_j(.|k) leaves with the beacon of k + 1 and is usable at k + 4: n^ij = 3 on the
    # predecessor links; the leader's beacon of k itself is usable at k + 3: n^i0 = 2.
    _, res, rec = run("dmpc-paper", *BEACONS)
    ks = instants(rec)
    n_k, n_i = rec["dmpc_n_k"][ks[1:], 0], rec["dmpc_n_i_k"][ks[1:], 0]
    assert (n_k[:, 1:] == 3).all() and np.diff(ks).tolist() == [4] * (len(ks) - 1)
    assert (n_i[:, 2:] == 3).all() and (n_i[1:, 1] == 2).all()  # follower 1 hears only the leader ...
    assert n_i[0, 1] == 0  # ... whose state at step 0 every follower knows from the start
    assert rec["dmpc_stale"][-1, 0, 1:].sum() == 0


def test_a_prescribed_delay_gives_the_same_wait():
    # tau = 0.3 s on every link: the information generated after k is read from k + 4 on.
    _, _, rec = run("dmpc-paper", 'network.delay={ type = "constant", value = 0.3 }', "simulation.duration=3.0")
    ks = instants(rec)
    assert np.diff(ks).tolist() == [4] * (len(ks) - 1)


def test_latency_beyond_the_bound_of_assumption_4_caps_the_wait_and_leaves_stale_links():
    sets = ['network={ type = "beacon", period = 0.1, latency = { type = "constant", value = 2.5 } }',
            "simulation.duration=6.0"]
    _, res, rec = run("dmpc-paper", *sets)
    n_k = rec["dmpc_n_k"][:, 0, 1]
    assert (n_k[np.isfinite(n_k)] == 19).all()  # N - 1: the stored plan runs out
    stale = rec["dmpc_stale"][-1, 0]
    assert stale[1] > 0 and (stale[2:] > stale[1]).all()  # the leader's link too; two links behind follower 1


def test_stale_neighbour_information_keeps_the_constraints():
    sets = ['network={ type = "beacon", period = 0.1, latency = { type = "uniform", low = 0.0, high = 0.5 }, '
            'loss = { type = "bernoulli", p = 0.9 } }', "simulation.duration=8.0", "seed=2"]
    _, res, rec = run("dmpc-paper", *sets)
    assert rec["dmpc_stale"][-1, 0, 1:].sum() > 0
    n_k = rec["dmpc_n_k"][:, 0, 1]
    assert n_k[np.isfinite(n_k)].max() <= 19
    x = res.states[:, 0, 1:]
    assert res.control[:, 0, 1:].max() <= 25 + TOL and x[..., 1].min() >= -TOL and x[..., 1].max() <= 8 + TOL
    assert np.abs(np.diff(x[..., 2], axis=0)).max() <= 3 + TOL
