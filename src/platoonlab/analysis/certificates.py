"""A delay-dependent stability certificate for the fixed-gain platoon (issue 5, first piece).

Error coordinates of the seed ("Closed-loop Dynamics"): for followers i = 1..N with the
linear consensus law and one delay tau on every link,

    x~' = A_0 x~ + A_d x~(t - tau),    A_0 = I_N (x) A,    A_d = -(H (x) B k^T),

with A = [[0, 1, 0], [0, 0, 1], [0, 0, -1/T]], B = [0, 0, 1/T]^T, k = (rho, beta, gamma)
and H = D - A_ff the followers' Laplacian pinned to the leader (D the degrees including
the leader link). For heterogeneous lags A_0 and A_d are block-diagonal per vehicle.

Reference condition (a standard one, not the seed's Theorem 1): the Lyapunov-Krasovskii
functional V = x^T P x + int_{t-tau}^t x^T Q x + tau int_{-tau}^0 int_{t+theta}^t x'^T R x'
with Jensen's inequality (Gu, Kharitonov & Chen, *Stability of Time-Delay Systems*, 2003;
Fridman, *Introduction to Time-Delay Systems*, 2014, Sect. 3.6) certifies stability for a
constant delay tau if P, Q, R > 0 and

    [ P A_0 + A_0^T P + Q - R    P A_d + R      tau A_0^T R ]
    [ *                          -Q - R         tau A_d^T R ]  < 0.
    [ *                          *              -R          ]

It is solved with cvxpy (Clarabel by default, SCS as fallback; the ``[lmi]`` extra), and a
solution is accepted only after an independent check: the eigenvalues of every LMI at the
returned matrices, with the margin stated. The largest certified tau is found by bisection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def closed_loop(alpha: np.ndarray, lag: np.ndarray, gains) -> tuple[np.ndarray, np.ndarray]:
    """(A_0, A_d) of the followers' error dynamics, each (3N, 3N)."""
    n = alpha.shape[0]
    f = np.arange(1, n)
    gains = np.broadcast_to(np.asarray(gains, dtype=float), (n, 3))
    H = np.diag(alpha[f].sum(axis=1)) - alpha[np.ix_(f, f)]
    blocks_a, blocks_bk = [], []
    for i in f:
        T = lag[i]
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / T]])
        B = np.array([[0.0], [0.0], [1.0 / T]])
        blocks_a.append(A)
        blocks_bk.append(B @ gains[i][None, :])
    m = len(f)
    A0 = np.zeros((3 * m, 3 * m))
    Ad = np.zeros((3 * m, 3 * m))
    for r in range(m):
        A0[3 * r:3 * r + 3, 3 * r:3 * r + 3] = blocks_a[r]
        for c in range(m):
            Ad[3 * r:3 * r + 3, 3 * c:3 * c + 3] = -H[r, c] * blocks_bk[r]
    return A0, Ad


@dataclass
class Certificate:
    tau: float  # certified delay [s]
    feasible: bool
    solver: str
    status: str
    margin: float  # largest eigenvalue of the LMIs at the solution (negative: holds)
    P: np.ndarray | None = None
    Q: np.ndarray | None = None
    R: np.ndarray | None = None


def _lmi_blocks(A0, Ad, tau, P, Q, R):
    return [[P @ A0 + A0.T @ P + Q - R, P @ Ad + R, tau * A0.T @ R],
            [(P @ Ad + R).T, -Q - R, tau * Ad.T @ R],
            [(tau * A0.T @ R).T, (tau * Ad.T @ R).T, -R]]


def check(A0, Ad, tau, P, Q, R) -> float:
    """Largest eigenvalue over the LMI and -P, -Q, -R at given matrices (< 0: certified)."""
    big = np.block(_lmi_blocks(A0, Ad, tau, P, Q, R))
    values = [np.linalg.eigvalsh((big + big.T) / 2).max()]
    values += [np.linalg.eigvalsh(-(M + M.T) / 2).max() for M in (P, Q, R)]
    return float(max(values))


def certify(A0: np.ndarray, Ad: np.ndarray, tau: float, solver: str | None = None, eps: float = 1e-6) -> Certificate:
    import cvxpy as cp

    n = A0.shape[0]
    P, Q, R = (cp.Variable((n, n), symmetric=True) for _ in range(3))
    blocks = _lmi_blocks(A0, Ad, tau, P, Q, R)
    lmi = cp.bmat(blocks)
    I = np.eye(n)
    constraints = [P >> eps * I, Q >> eps * I, R >> eps * I, (lmi + lmi.T) / 2 << -eps * np.eye(3 * n),
                   cp.trace(P) <= 1e4]  # normalization (the LMIs are homogeneous)
    problem = cp.Problem(cp.Minimize(0), constraints)
    chosen = solver or ("CLARABEL" if "CLARABEL" in cp.installed_solvers() else "SCS")
    try:
        problem.solve(solver=chosen)
    except cp.error.SolverError:
        chosen = "SCS"
        problem.solve(solver=chosen)
    if P.value is None:
        return Certificate(tau, False, chosen, str(problem.status), np.inf)
    margin = check(A0, Ad, tau, P.value, Q.value, R.value)
    return Certificate(tau, margin < 0, chosen, str(problem.status), margin, P.value, Q.value, R.value)


def largest_certified_delay(A0, Ad, high: float = 2.0, resolution: float = 0.005) -> Certificate:
    """Bisection on tau; the returned certificate is the last accepted one (tau = 0 if none)."""
    best = certify(A0, Ad, 0.0)
    if not best.feasible:
        return best
    low = 0.0
    top = certify(A0, Ad, high)
    if top.feasible:
        return top
    while high - low > resolution:
        mid = 0.5 * (low + high)
        cert = certify(A0, Ad, mid)
        if cert.feasible:
            low, best = mid, cert
        else:
            high = mid
    return best
