"""An assumed trajectory (Yan 2020, eq. 23) older than its horizon (q > N: delays beyond
Assumption 4, e.g. an injected delay) is the terminal law's continuation, as if shifted one
period at a time (the property test found it failing with an IndexError)."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.control.dmpc.trajectories import shifted


@pytest.mark.parametrize("q", [0, 1, 3, 5, 6, 7, 19])
def test_a_shift_by_q_periods_is_q_shifts_by_one(q: int):
    rng = np.random.default_rng(q)
    M, N, T = 4, 5, 0.1
    traj = rng.normal(size=(M, 3, N + 1))
    keep, gain = 1 - T / np.array([0.5, 0.4, 0.6, 0.2]), T / np.array([0.5, 0.4, 0.6, 0.2])
    K = -np.abs(rng.normal(size=(M, 3)))
    x_des = np.broadcast_to(rng.normal(size=(M, 3, 1)), (M, 3, N + 1)).copy()  # the same at every sample
    u_des = np.broadcast_to(rng.normal(size=(M, 1)), (M, N + 1)).copy()
    once = shifted(traj, np.full(M, q), T, keep, gain, K, x_des, u_des)
    stepwise = traj
    for _ in range(q):
        stepwise = shifted(stepwise, np.ones(M, dtype=int), T, keep, gain, K, x_des, u_des)
    np.testing.assert_array_equal(once, stepwise)
    assert once.shape == (M, 3, N + 1)


def test_pairs_of_different_ages_beyond_the_horizon_each_get_their_own():
    M, N, T = 3, 2, 0.1
    traj = np.arange(M * 3 * (N + 1), dtype=float).reshape(M, 3, N + 1)
    ones = np.ones(M)
    args = (T, 0.8 * ones, 0.2 * ones, np.tile([-1.0, -2.0, -0.5], (M, 1)), np.zeros((M, 3, N + 1)),
            np.zeros((M, N + 1)))
    q = np.array([0, 2, 14])
    mixed = shifted(traj, q, *args)
    for m in range(M):
        alone = shifted(traj[m:m + 1], q[m:m + 1], T, *(a[m:m + 1] for a in args[1:]))
        np.testing.assert_array_equal(mixed[m], alone[0])
    np.testing.assert_array_equal(mixed[0], traj[0])
