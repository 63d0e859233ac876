"""String stability of linear platoons in the frequency domain (issue 5, item 7).

For the linear consensus law (the adaptive-sync protocol with fixed gains) with one
constant communication delay tau on every link, the followers' small-signal dynamics are

    s^2 (T_i s + 1) X_i = - e^{-s tau} p_i(s) sum_j alpha_ij (X_i - X_j),
    p_i(s) = rho + beta s + gamma s^2,

(the constant spacing offsets drop out). Solving for the followers' positions given the
leader's, X_f = H(s) X_0, gives the spacing errors E_i = X_{i-1} - X_i in response to the
leader's motion, and their peak gains along the platoon: the platoon is (strictly) string
stable when sup_w |E_i(jw)| does not grow with i. For P-F this reduces to the classical
predecessor-to-follower transfer p e^{-s tau} / (s^2 (T s + 1) + p e^{-s tau}).
"""

from __future__ import annotations

import numpy as np


def spacing_error_response(alpha: np.ndarray, lag: np.ndarray, gains: np.ndarray, tau: float,
                           omega: np.ndarray) -> np.ndarray:
    """|E_i(j w) / X_0(j w)| for followers i = 1..N-1, shape (W, N-1).

    alpha: (N, N) weighted adjacency (i receives from j), vehicle 0 the leader; lag: (N,) [s];
    gains: (3,) or (N, 3) fixed (rho, beta, gamma) of each follower; tau: delay [s].
    """
    n = alpha.shape[0]
    gains = np.broadcast_to(np.asarray(gains, dtype=float), (n, 3))
    f = np.arange(1, n)
    out = np.empty((omega.size, n - 1))
    for w_index, w in enumerate(omega):
        s = 1j * w
        delay = np.exp(-s * tau)
        p = gains[f, 0] + gains[f, 1] * s + gains[f, 2] * s * s  # (N-1,)
        plant = s * s * (lag[f] * s + 1.0)
        a_ff = alpha[np.ix_(f, f)]
        degree = alpha[f].sum(axis=1)
        M = np.diag(plant + delay * p * degree) - delay * p[:, None] * a_ff
        rhs = delay * p * alpha[f, 0]
        x = np.linalg.solve(M, rhs)  # followers per unit leader motion
        ahead = np.concatenate([[1.0], x[:-1]])
        out[w_index] = np.abs(ahead - x)
    return out


def peak_gains(alpha, lag, gains, tau, omega=None) -> np.ndarray:
    """sup_w |E_i| for each follower (N-1,), over a log grid of frequencies [rad/s]."""
    omega = np.logspace(-3, 2, 4000) if omega is None else omega
    return spacing_error_response(alpha, lag, gains, tau, omega).max(axis=0)
