"""Terminal ingredients of the DMPC (Yan et al. 2020, Lemma 1, eq. (20)).

K_i is the discrete LQR gain of (A_i, B_i) for weights (Q_i, R_i) (u = K x), P_i the unique
positive definite solution of the Lyapunov equation (20)

    P_i = (A_i + B_i K_i)^T P_i (A_i + B_i K_i) + Q_i + K_i^T R_i K_i,

and the terminal set Omega_i(eps) = {x : x^T P_i x <= eps^2}. The largest eps for which
every state of Omega_i, under u = K_i x, satisfies linear constraints f^T x <= h (state,
input f = K^T g, and jerk rows f = (A + B K - I)^T e_a / T) is
eps = min_j h_j / sqrt(f_j^T P_i^-1 f_j) (the support function of the ellipsoid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are, solve_discrete_lyapunov


@dataclass(frozen=True)
class Terminal:
    K: np.ndarray  # (1, 3)
    P: np.ndarray  # (3, 3)


def terminal_ingredients(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> Terminal:
    X = solve_discrete_are(A, B, Q, R)
    K = -np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)
    closed = A + B @ K
    P = solve_discrete_lyapunov(closed.T, Q + K.T @ R @ K)
    return Terminal(K=K, P=(P + P.T) / 2)


def largest_epsilon(terminal: Terminal, A: np.ndarray, B: np.ndarray, T: float, bounds: dict) -> float:
    """Largest eps with Omega(eps) inside the constraints, in error coordinates.

    bounds: {"speed": (lo, hi), "accel": (lo, hi), "input": (lo, hi), "jerk": (lo, hi)} on the
    errors x = [p, v, a] - x_des and u - u_des (each lo < 0 < hi), jerk = (a(k+1) - a(k))/T.
    """
    P_inv = np.linalg.inv(terminal.P)
    K = terminal.K[0]
    closed = A + B @ terminal.K
    rows = {"speed": np.array([0.0, 1.0, 0.0]), "accel": np.array([0.0, 0.0, 1.0]), "input": K,
            "jerk": (closed[2] - np.array([0.0, 0.0, 1.0])) / T}
    eps = np.inf
    for name, (lo, hi) in bounds.items():
        f = rows[name]
        scale = np.sqrt(f @ P_inv @ f)
        eps = min(eps, hi / scale, -lo / scale)
    return float(eps)
