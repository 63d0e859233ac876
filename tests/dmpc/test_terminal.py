"""Yan et al. 2020: the printed terminal gains and Lyapunov matrices, and the model."""

import numpy as np
import pytest

from platoonlab.control.dmpc.model import DmpcVehicle
from platoonlab.control.dmpc.terminal import largest_epsilon, terminal_ingredients

T = 0.1
# Section 5.1 and eq. (33): varsigma_i, K_i and P_i as printed (two decimals).
PRINTED = {
    1: (0.5, [-3.34, -6.59, -3.51], [[78.98, 54.03, 5.99], [54.03, 95.30, 11.23], [5.99, 11.23, 6.47]]),
    2: (0.6, [-3.65, -7.26, -4.02], [[79.46, 54.95, 6.57], [54.95, 97.10, 12.39], [6.57, 12.39, 7.18]]),
    3: (0.4, [-2.93, -5.76, -2.90], [[78.54, 53.17, 5.45], [53.17, 93.63, 10.16], [5.45, 10.16, 5.83]]),
    4: (0.2, [-1.73, -3.37, -1.24], [[77.83, 51.83, 4.62], [51.83, 91.04, 8.52], [4.62, 8.52, 4.93]]),
    5: (0.8, [-4.10, -8.25, -4.84], [[80.45, 56.88, 7.80], [56.88, 100.93, 14.90], [7.80, 14.90, 8.80]]),
}


@pytest.mark.parametrize("i", sorted(PRINTED))
def test_terminal_gains_and_lyapunov_matrices_equal_the_printed_ones(i):
    varsigma, K, P = PRINTED[i]
    A, B = DmpcVehicle(varsigma).discrete(T)
    term = terminal_ingredients(A, B, 4 * np.eye(3), np.array([[0.1]]))  # Q_i = 4 I, R_i = 0.1
    np.testing.assert_allclose(term.K[0], K, atol=0.005 + 1e-12)
    np.testing.assert_allclose(term.P, P, atol=0.005 + 1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_for_other_weights_they_solve_the_riccati_and_lyapunov_equations(seed):
    rng = np.random.default_rng(seed)
    A, B = DmpcVehicle(rng.uniform(0.2, 1.0)).discrete(T)
    M = rng.normal(size=(3, 3))
    Q = M @ M.T + 0.1 * np.eye(3)
    R = np.array([[rng.uniform(0.01, 2.0)]])
    term = terminal_ingredients(A, B, Q, R)
    K, P = term.K, term.P
    closed = A + B @ K
    np.testing.assert_allclose(P, closed.T @ P @ closed + Q + K.T @ R @ K, atol=1e-8)  # eq. (20)
    assert np.all(np.linalg.eigvalsh(P) > 0) and np.all(np.abs(np.linalg.eigvals(closed)) < 1)
    # K is optimal: no perturbation of it lowers the infinite-horizon cost x0^T P x0.
    x0 = rng.normal(size=3)
    for _ in range(10):
        Kp = K + 1e-3 * rng.normal(size=K.shape)
        Cp = A + B @ Kp
        if np.max(np.abs(np.linalg.eigvals(Cp))) >= 1:
            continue
        from scipy.linalg import solve_discrete_lyapunov
        Pp = solve_discrete_lyapunov(Cp.T, Q + Kp.T @ R @ Kp)
        assert x0 @ Pp @ x0 >= x0 @ P @ x0 - 1e-9


def test_terminal_set_radius_is_the_support_function_bound():
    A, B = DmpcVehicle(0.5).discrete(T)
    term = terminal_ingredients(A, B, 4 * np.eye(3), np.array([[0.1]]))
    # Errors around the paper's operating point v0 = 5 m/s: v in [0, 8], a in [-6, 6],
    # u in [-25, 25], jerk in [-3, 3].
    bounds = {"speed": (-5.0, 3.0), "accel": (-6.0, 6.0), "input": (-25.0, 25.0), "jerk": (-3.0, 3.0)}
    eps = largest_epsilon(term, A, B, T, bounds)
    # Check by sampling the ellipsoid's boundary: every constraint holds, and one is tight.
    rng = np.random.default_rng(0)
    L = np.linalg.cholesky(np.linalg.inv(term.P))
    x = eps * (L @ (lambda d: d / np.linalg.norm(d, axis=0))(rng.normal(size=(3, 200000))))
    u = term.K @ x
    jerk = ((A + B @ term.K) @ x - x)[2] / T
    worst = max(np.abs(x[1]).max() / 3.0, np.abs(x[2]).max() / 6.0, np.abs(u).max() / 25.0, np.abs(jerk).max() / 3.0)
    assert 0.99 < worst <= 1.0 + 1e-9
    assert eps > 0.3  # the paper's choice eps_i = 0.3 lies inside the computed bound


def test_feedback_linearization_gives_the_lag_model():
    veh = DmpcVehicle(0.5, mass=1500.0)
    v, a, u = 20.0, 0.7, 1.3
    c = veh.linearizing_throttle(u, v, a)
    assert veh.jerk(v, a, c) == pytest.approx((u - a) / 0.5, rel=1e-12)  # eq. (8)
    wrong = veh.jerk(v, a, veh.linearizing_throttle(u, v, a, mass_estimate=1350.0))
    assert abs(wrong - (u - a) / 0.5) > 0.1  # a 10 % mass error breaks the exact linearization
