"""The seed's stability conditions, Theorems 1-3, as transcribed (Petrillo 2018 seed): not sound.

Every Certificate made here has ``sound = False`` and a ``why`` (dimensionally inconsistent as
transcribed; the scaling argument is in docs/certificates.md): ``certify`` computes them only
with ``--printed`` and never accepts them.

What was taken, and why (the presentation states the LMIs without proofs; the proofs
are in TR-C 86 (2018), CDC 2018 and Computer Communications 122 (2018), not available
here):

- F(t) = A_0 + sum_l C_l(t) + sum_p C^_p(t): the delay-free closed loop, the matrix left
  by the Newton-Leibniz transformation x(t - tau) = x(t) - int_{t-tau}^t x'(s) ds that the
  (1 - d) factors and the P C R^-1 C^T P terms of these conditions come from;
- d_l, d_p: bounds on the delays' rates, tau_l'(t) <= d_l < 1 (0 for constant delays,
  tau*/2 for the sinusoid tau*/2 (1 + sin t) of the empirical margin);
- every delay bounded by the same tau* (the theorems' tau* = max over them).

Theorem 1 (delay bound tau*): P, Q_l, Q_p, R > 0, eta > 0 with

    eta q tau*/2 R - (1 - d_l) Q_l < 0,   eta m tau*/2 R - (1 - d_p) Q_p < 0,
    F^T P + P F + (q + m) tau* M + (1/eta) (sum Q_l + sum Q_p) < 0,
    M = sum_l P C_l R^-1 C_l^T P + sum_p P C^_p R^-1 C^_p^T P + R,

made linear by the Schur complement of the R^-1 terms. As printed, eta is immaterial:
(Q_l, Q_p) -> eta (Q_l, Q_p) maps a solution for one eta onto one for any other.

Theorem 2 (H-infinity, gamma): P, Q, M_l, M~_p > 0 with N = sum tau_l* M_l + sum sigma_p* M~_p,

    F^T P + P F + sum Q + A_0^T N A_0 + I < 0,   C^T N C - (1 - d) Q < 0 (each delay),
    E~^T N E~ - gamma^2 I < 0;

minimizing gamma.

Theorem 3 (resilient controller, 2N in the seed, 3N here with the engine lag): P, S_p > 0
with tau*/2 P - (1 - d_p) S_p < 0 and

    tau* < || Q - sum S_p || / || sum_p P C_p P^-1 C_p^T P^T + P / 2 ||,

read with F^T P + P F = -Q (Q = I chosen), "||Q - sum S_p||" as its smallest eigenvalue
(a norm would grow with S_p and certify any delay), and the smallest admissible S_p.

These conditions are checked against exact and simulated margins in the tests and by
``platoonlab certify``; where a printed condition certifies more than the exact margin,
the report says so (see docs/certificates.md: they are not invariant to the time unit).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from .certificates import largest_certified_delay
from .closed_loop import ClosedLoop
from .lmi import Certificate, largest_eigenvalue, solve

THEOREM1 = "theorem 1 (as transcribed, dimensionally inconsistent)"
THEOREM2 = "theorem 2 (as transcribed, dimensionally inconsistent)"
THEOREM3 = "theorem 3 (as transcribed, dimensionally inconsistent)"

# Why none of them is a certificate (docs/certificates.md, "The seed's theorems"): never accepted.
WHY = {
    THEOREM1: "as transcribed, M adds R (units of P) to P C R^-1 C^T P (units of P/s^2): scaling the loop's "
              "time by c maps solutions (P, Q, R) to (P, cQ, cR) at the same tau*, while the true margin "
              "scales as 1/c, so for fast enough loops tau* exceeds it; not a proof",
    THEOREM2: "as transcribed, nothing couples gamma to P: M -> 0 satisfies every LMI whenever F is Hurwitz, "
              "so the infimum of gamma is 0, below the exact L2 gain of any loop; not a proof",
    THEOREM3: "as read, P/2 (units of P) next to P C P^-1 C^T P (units of P/s^2): not invariant to the time "
              "unit, above the exact margin for x' = -5 x(t - tau); not a proof",
}


def _printed(cert: Certificate) -> Certificate:
    cert.sound, cert.why = False, WHY[cert.condition]
    return cert


def _count(loop: ClosedLoop, kind: str) -> int:
    return loop.q if kind == "leader" else loop.m


def theorem1_check(loops: list[ClosedLoop], tau: float, d: float, eta: float, mats: dict) -> float:
    P, Q, R = mats["P"], mats["Q"], mats["R"]
    values = [-P, -R] + [-q for q in Q]
    for loop in loops:
        K = len(loop.terms)
        F = loop.F
        R_inv = np.linalg.inv(R)
        M = sum((P @ t.matrix @ R_inv @ t.matrix.T @ P for t in loop.terms), R)
        values.append(F.T @ P + P @ F + K * tau * M + sum(Q, np.zeros_like(P)) / eta)
        for term, Qk in zip(loop.terms, Q):
            values.append(eta * _count(loop, term.kind) * tau / 2 * R - (1 - d) * Qk)
    return largest_eigenvalue(values)


def theorem1(loops: list[ClosedLoop] | ClosedLoop, tau: float, d: float = 0.0, eta: float = 1.0,
             solver: str | None = None, eps: float = 1e-6) -> Certificate:
    import cvxpy as cp

    loops = [loops] if isinstance(loops, ClosedLoop) else loops
    n, K = loops[0].size, len(loops[0].terms)
    P = cp.Variable((n, n), symmetric=True)
    R = cp.Variable((n, n), symmetric=True)
    Q = [cp.Variable((n, n), symmetric=True) for _ in range(K)]
    I = np.eye(n)
    cons = [P >> eps * I, R >> eps * I, cp.trace(P) <= 1e4] + [q >> eps * I for q in Q]
    for loop in loops:
        F = loop.F
        head = F.T @ P + P @ F + K * tau * R + sum(Q[1:], Q[0]) / eta
        row = [head] + [np.sqrt(K * tau) * P @ t.matrix for t in loop.terms]
        blocks = [row]
        for k in range(K):
            blocks.append([(np.sqrt(K * tau) * P @ loop.terms[k].matrix).T]
                          + [-R if j == k else np.zeros((n, n)) for j in range(K)])
        big = cp.bmat(blocks)
        cons.append((big + big.T) / 2 << -eps * np.eye(big.shape[0]))
        for term, q in zip(loop.terms, Q):
            cons.append(eta * _count(loop, term.kind) * tau / 2 * R - (1 - d) * q << -eps * I)
    problem = cp.Problem(cp.Minimize(0), cons)
    used, status, seconds = solve(problem, solver)
    params = {"tau": tau, "d": d, "eta": eta, "q": loops[0].q, "m": loops[0].m, "vertices": len(loops)}
    if P.value is None:
        return _printed(Certificate(THEOREM1, tau, False, used, status, np.inf, seconds, parameters=params))
    mats = {"P": P.value, "R": R.value, "Q": [q.value for q in Q]}
    margin = theorem1_check(loops, tau, d, eta, mats)
    return _printed(Certificate(THEOREM1, tau, margin < 0, used, status, margin, seconds, mats, params))


def theorem1_condition(loops, h, d, eta: float = 1.0, solver=None):
    """Adapter for certificates.largest_certified_delay (d = None, no rate bound: not covered)."""
    if d is None:
        return _printed(Certificate(THEOREM1, h, False, "none", "needs a rate bound d < 1", np.inf))
    return theorem1(loops, h, d, eta, solver)


def theorem2_check(loop: ClosedLoop, tau: float, d: float, gamma2: float, mats: dict) -> float:
    P, Q, M = mats["P"], mats["Q"], mats["M"]
    N = tau * sum(M, np.zeros_like(P))
    values = [-P] + [-q for q in Q] + [-m for m in M]
    values.append(loop.F.T @ P + P @ loop.F + sum(Q, np.zeros_like(P)) + loop.A0.T @ N @ loop.A0 + np.eye(loop.size))
    values += [t.matrix.T @ N @ t.matrix - (1 - d) * q for t, q in zip(loop.terms, Q)]
    values.append(loop.E.T @ N @ loop.E - gamma2 * np.eye(loop.E.shape[1]))
    return largest_eigenvalue(values)


def theorem2(loop: ClosedLoop, tau: float, d: float = 0.0, solver: str | None = None,
             eps: float = 1e-6) -> Certificate:
    """Minimize gamma under Theorem 2's LMIs (each M > eps I: the infimum is approached as eps -> 0)."""
    import cvxpy as cp

    n, K = loop.size, len(loop.terms)
    P = cp.Variable((n, n), symmetric=True)
    Q = [cp.Variable((n, n), symmetric=True) for _ in range(K)]
    M = [cp.Variable((n, n), symmetric=True) for _ in range(K)]
    g = cp.Variable(nonneg=True)
    I = np.eye(n)
    N = tau * sum(M[1:], M[0])
    cons = [P >> eps * I] + [q >> eps * I for q in Q] + [m >> eps * I for m in M]
    first = loop.F.T @ P + P @ loop.F + sum(Q[1:], Q[0]) + loop.A0.T @ N @ loop.A0 + I
    cons.append((first + first.T) / 2 << -eps * I)
    for t, q in zip(loop.terms, Q):
        lmi = t.matrix.T @ N @ t.matrix - (1 - d) * q
        cons.append((lmi + lmi.T) / 2 << -eps * I)
    last = loop.E.T @ N @ loop.E - g * np.eye(loop.E.shape[1])
    cons.append((last + last.T) / 2 << -eps * np.eye(loop.E.shape[1]))
    problem = cp.Problem(cp.Minimize(g), cons)
    used, status, seconds = solve(problem, solver)
    params = {"tau": tau, "d": d, "eps": eps}
    if P.value is None or g.value is None:
        return _printed(Certificate(THEOREM2, np.inf, False, used, status, np.inf, seconds, parameters=params))
    mats = {"P": P.value, "Q": [q.value for q in Q], "M": [m.value for m in M]}
    gamma2 = float(g.value) * (1 + 1e-6) + 1e-12
    margin = theorem2_check(loop, tau, d, gamma2, mats)
    return _printed(Certificate(THEOREM2, float(np.sqrt(gamma2)), margin < 0, used, status, margin, seconds,
                                mats, params))


def theorem3_bound(loop: ClosedLoop, tau: float, d: float = 0.0, Q: np.ndarray | None = None) -> tuple[float, dict]:
    """(right-hand side of Theorem 3 at tau, matrices); certified when tau < the bound."""
    n = loop.size
    Q = np.eye(n) if Q is None else Q
    F = loop.F
    if np.linalg.eigvals(F).real.max() >= 0:
        return -np.inf, {}
    P = solve_continuous_lyapunov(F.T, -Q)  # F^T P + P F = -Q
    P = (P + P.T) / 2
    S = [(tau / (2 * (1 - d)) + 1e-9) * P for _ in loop.terms]  # (about) the smallest admissible S_p
    numerator = float(np.linalg.eigvalsh(Q - sum(S, np.zeros((n, n)))).min())
    P_inv = np.linalg.inv(P)
    D = sum((P @ t.matrix @ P_inv @ t.matrix.T @ P.T for t in loop.terms), P / 2)
    return numerator / float(np.linalg.norm(D, 2)), {"P": P, "S": S, "Q": Q}


def theorem3(loop: ClosedLoop, tau: float, d: float = 0.0) -> Certificate:
    bound, mats = theorem3_bound(loop, tau, d)
    if not mats:
        return _printed(Certificate(THEOREM3, tau, False, "closed form", "F not Hurwitz", np.inf))
    values = [-mats["P"]] + [tau / 2 * mats["P"] - (1 - d) * s for s in mats["S"]]
    margin = max(largest_eigenvalue(values), tau - bound)
    return _printed(Certificate(THEOREM3, tau, margin < 0, "closed form", "evaluated", margin, 0.0, mats,
                                {"tau": tau, "d": d, "bound": bound}))


def theorem3_condition(loops, h, d):
    """Adapter for certificates.largest_certified_delay (d = None, no rate bound: not covered)."""
    if d is None:
        return _printed(Certificate(THEOREM3, h, False, "closed form", "needs a rate bound d < 1", np.inf))
    return theorem3(loops[0], h, d)


def largest_theorem3_delay(loop: ClosedLoop, d=0.0, high: float = 5.0, resolution: float = 1e-4) -> Certificate:
    return largest_certified_delay(theorem3_condition, [loop], d, high, resolution)
