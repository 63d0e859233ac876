"""Reference delay-dependent certificates for x' = A_0 x + sum_k A_k x(t - tau_k(t)) (+ E w).

A standard condition (not the seed's): the Lyapunov-Krasovskii functional

    V = x^T P x + sum_k int_{t-tau_k(t)}^t x^T Q_k x ds + h sum_k int_{-h}^0 int_{t+th}^t x'^T R_k x' ds dth

with Jensen's inequality h int_{t-tau_k}^t x'^T R_k x' >= (x - x_k)^T R_k (x - x_k) (Gu,
Kharitonov & Chen, *Stability of Time-Delay Systems*, 2003; Fridman, *Introduction to
Time-Delay Systems*, 2014, Sect. 3.6, here with one Q_k, R_k per delay). For delays
0 <= tau_k(t) <= h with tau_k' <= d < 1 (d = None: fast-varying, no rate bound, Q_k = 0)
and xi = [x, x_1 .. x_K], V' <= xi^T (Psi + h^2 L^T R L) xi < 0 with R = sum_k R_k,
L = [A_0, A_1 .. A_K] and

    Psi = [ P A_0 + A_0^T P + sum Q_k - sum R_k    P A_k + R_k              ]
          [ *                                      -(1 - d) Q_k - R_k (diag) ],

an LMI as it stands (L is constant, so h^2 L^T R L is affine in the R_k).

The L2 gain (Theorem 2's question, answered soundly): with w and z = x, V' + z^T z -
gamma^2 w^T w < 0 adds I to the (x, x) block, P E to (x, w), -gamma^2 I to (w, w) and E to L;
minimizing gamma^2 gives an upper bound of sup ||x||_2 / ||w||_2 over all such delays.
It can never be below the frequency-domain gain at a constant delay (a member of the
class), :func:`l2_gain_at_constant_delay`, which the tests use as the ground truth.

Several closed loops (the vertices of a gain box) share one functional: the conditions
are affine in the A_k, so a common (P, Q_k, R_k) certifies every convex combination.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .closed_loop import ClosedLoop
from .lmi import Certificate, bisect, largest_eigenvalue, solve

REFERENCE = "reference (Jensen LK)"
REFERENCE_HINF = "reference H-inf (Jensen LK)"
WHY_REFERENCE = ("Lyapunov-Krasovskii functional with Jensen's inequality (Fridman 2014, Sect. 3.6), "
                 "dimensionally consistent (scaling time by c scales the bound by 1/c); accepted only after "
                 "the eigenvalues of every LMI at the returned matrices are checked negative")


def _blocks(loop: ClosedLoop, h: float, d, P, Q, R, gamma2=None, with_w=False):
    """The blocks of Psi + h^2 L^T R L (numpy or cvxpy), and L, R_sum for the Schur form."""
    K = len(loop.terms)
    A = [t.matrix for t in loop.terms]
    A0 = loop.A0
    rate = 0.0 if d is None else d  # a number, or a cvxpy parameter expression (reference_stability)
    R_sum = sum(R[1:], R[0])
    top = P @ A0 + A0.T @ P - R_sum
    if d is not None:
        top = top + sum(Q[1:], Q[0])
    if with_w:
        top = top + np.eye(loop.size)
    n_blk = K + 1 + (1 if with_w else 0)
    psi = [[None] * n_blk for _ in range(n_blk)]
    psi[0][0] = top
    for k in range(K):
        psi[0][k + 1] = P @ A[k] + R[k]
        psi[k + 1][0] = (P @ A[k] + R[k]).T
        for j in range(K):
            if j != k:
                psi[k + 1][j + 1] = np.zeros_like(A0)
            elif d is None:  # fast-varying: no Q_k term
                psi[k + 1][j + 1] = -R[k]
            else:
                psi[k + 1][j + 1] = -(1 - rate) * Q[k] - R[k]
    L = [A0] + A
    if with_w:
        w = loop.E.shape[1]
        psi[0][K + 1] = P @ loop.E
        psi[K + 1][0] = (P @ loop.E).T
        for k in range(K):
            psi[k + 1][K + 1] = np.zeros((loop.size, w))
            psi[K + 1][k + 1] = np.zeros((w, loop.size))
        psi[K + 1][K + 1] = -gamma2 * np.eye(w)
        L = L + [loop.E]
    return psi, L, R_sum


def reference_check(loops: list[ClosedLoop], h: float, d, mats: dict, gamma2=None) -> float:
    """Largest eigenvalue over the LMIs (original form) and -P, -Q_k, -R_k at given matrices."""
    P, Q, R = mats["P"], mats["Q"], mats["R"]
    with_w = gamma2 is not None
    values = [-P] + [-Rk for Rk in R] + ([-Qk for Qk in Q] if d is not None else [])
    for loop in loops:
        psi, L, R_sum = _blocks(loop, h, d, P, Q, R, gamma2, with_w)
        Lm = np.hstack(L)
        values.append(np.block(psi) + h * h * Lm.T @ R_sum @ Lm)
    return largest_eigenvalue(values)


def _variables(n: int, K: int):
    import cvxpy as cp

    P = cp.Variable((n, n), symmetric=True)
    Q = [cp.Variable((n, n), symmetric=True) for _ in range(K)]
    R = [cp.Variable((n, n), symmetric=True) for _ in range(K)]
    return P, Q, R


_PROBLEMS: dict = {}  # compiled reference problems, reused across a bisection (h, d are parameters)


def _reference_problem(loops: list[ClosedLoop], fast: bool, eps: float):
    """The reference LMI of ``loops`` with h^2 and 1 - d as cvxpy parameters (DPP): compiled once,
    then each solve of a bisection only changes two numbers (cvxpy's compilation, not the solver,
    was most of the time of a small LMI)."""
    import cvxpy as cp

    key = (tuple((lp.A0.tobytes(), tuple(t.matrix.tobytes() for t in lp.terms)) for lp in loops), fast, eps)
    if key in _PROBLEMS:
        return _PROBLEMS[key]
    n, K = loops[0].size, len(loops[0].terms)
    P, Q, R = _variables(n, K)
    h2, keep = cp.Parameter(nonneg=True), cp.Parameter(nonneg=True)  # h^2 and 1 - d
    cons = [P >> eps * np.eye(n), cp.trace(P) <= 1e4]  # normalization: the LMIs are homogeneous
    cons += [Rk >> eps * np.eye(n) for Rk in R]
    if not fast:
        cons += [Qk >> eps * np.eye(n) for Qk in Q]
    for loop in loops:
        psi, L, R_sum = _blocks(loop, 0.0, None if fast else 1 - keep, P, Q, R)
        Lm = np.hstack(L)
        big = cp.bmat(psi) + h2 * (Lm.T @ R_sum @ Lm)  # affine in R: no Schur complement needed
        cons.append((big + big.T) / 2 << -eps * np.eye(big.shape[0]))
    problem = (cp.Problem(cp.Minimize(0), cons), P, Q, R, h2, keep)
    if len(_PROBLEMS) > 64:
        _PROBLEMS.clear()
    _PROBLEMS[key] = problem
    return problem


def reference_stability(loops: list[ClosedLoop] | ClosedLoop, h: float, d: float | None = 0.0,
                        solver: str | None = None, eps: float = 1e-6) -> Certificate:
    """Is every loop stable for all delays in [0, h] with rate <= d? (the LK/Jensen LMI)."""
    loops = [loops] if isinstance(loops, ClosedLoop) else loops
    n, K = loops[0].size, len(loops[0].terms)
    problem, P, Q, R, h2, keep = _reference_problem(loops, d is None, eps)
    h2.value, keep.value = h * h, 1.0 if d is None else 1.0 - d
    used, status, seconds = solve(problem, solver)
    params = {"h": h, "d": d, "vertices": len(loops), "delays": K, "grouping": loops[0].grouping}
    if P.value is None:
        return Certificate(REFERENCE, h, False, used, status, np.inf, seconds, parameters=params, why=WHY_REFERENCE)
    mats = {"P": P.value, "Q": [q.value for q in Q] if d is not None else [], "R": [r.value for r in R]}
    if d is None:
        mats["Q"] = [np.zeros((n, n))] * K
    margin = reference_check(loops, h, d, mats)
    return Certificate(REFERENCE, h, margin < 0, used, status, margin, seconds, mats, params, why=WHY_REFERENCE)


def reference_l2_gain(loop: ClosedLoop, h: float, d: float | None = 0.0, solver: str | None = None,
                      eps: float = 1e-7) -> Certificate:
    """Smallest certified gamma with ||x||_2 < gamma ||w||_2 for all delays in [0, h], rate <= d.

    gamma^2 is minimized; if the independent check fails at the (inaccurate) optimum, the
    LMIs are solved again as a feasibility problem at gamma 2 %, then 10 % above it.
    """
    import cvxpy as cp

    n, K = loop.size, len(loop.terms)
    params = {"h": h, "d": d, "delays": K, "grouping": loop.grouping}
    target, total = None, 0.0
    for factor in (None, 1.02, 1.1):
        P, Q, R = _variables(n, K)
        g = cp.Variable(nonneg=True)
        cons = [P >> eps * np.eye(n)] + [Rk >> eps * np.eye(n) for Rk in R]
        if d is not None:
            cons += [Qk >> eps * np.eye(n) for Qk in Q]
        if factor is not None:
            cons.append(g == target * factor ** 2)
        psi, L, R_sum = _blocks(loop, h, d, P, Q, R, g, with_w=True)
        Lm = np.hstack(L)
        big = cp.bmat(psi) + h * h * Lm.T @ R_sum @ Lm
        cons.append((big + big.T) / 2 << -eps * np.eye(big.shape[0]))
        problem = cp.Problem(cp.Minimize(g if factor is None else 0), cons)
        used, status, seconds = solve(problem, solver)
        total += seconds
        if P.value is None or g.value is None:
            return Certificate(REFERENCE_HINF, np.inf, False, used, status, np.inf, total, parameters=params,
                               why=WHY_REFERENCE)
        mats = {"P": P.value, "Q": [q.value for q in Q] if d is not None else [np.zeros((n, n))] * K,
                "R": [r.value for r in R]}
        gamma2 = float(g.value) * (1 + 1e-6) + 1e-9  # the check at a hair above the optimum
        margin = reference_check([loop], h, d, mats, gamma2)
        params["retries"] = 0 if factor is None else (1 if factor == 1.02 else 2)
        if margin < 0:
            break
        target = float(g.value) if target is None else target
    return Certificate(REFERENCE_HINF, float(np.sqrt(gamma2)), margin < 0, used, status, margin, total,
                       mats, params, why=WHY_REFERENCE)


def l2_gain_at_constant_delay(loop: ClosedLoop, tau: float, omega: np.ndarray | None = None) -> float:
    """sup_w sigma_max((jw I - A_0 - sum A_k e^{-jw tau})^{-1} E): the exact L2 gain w -> x when
    every delay is the constant tau (a lower bound of any sound gamma for delays <= tau)."""
    omega = np.logspace(-3, 2, 2000) if omega is None else omega
    A_sum = sum((t.matrix for t in loop.terms), np.zeros_like(loop.A0))
    eye = np.eye(loop.size)
    best = 0.0
    w = np.concatenate([[0.0], omega])
    for chunk in np.array_split(w, max(1, w.size // 250)):  # batched solves, bounded memory
        s = 1j * chunk[:, None, None]
        M = s * eye - loop.A0 - A_sum * np.exp(-s * tau)
        G = np.linalg.solve(M, np.broadcast_to(loop.E, (chunk.size,) + loop.E.shape))
        best = max(best, float(np.linalg.svd(G, compute_uv=False)[:, 0].max()))
    return best


def largest_certified_delay(condition: Callable[..., Certificate], loops, d: float | Callable | None = 0.0,
                            high: float = 2.0, resolution: float = 0.005, first_guess: float | None = None,
                            **kwargs) -> Certificate:
    """Bisection on the delay bound h of a stability condition(loops, h, d, ...).

    d: a rate bound, or a function of h (e.g. h/2 for tau(t) = h/2 (1 + sin t)); a rate at
    or above 1 is not certifiable by a condition needing d < 1 (rejected, not extrapolated).
    ``high`` brackets the search (a sound bound never exceeds the exact margin, which is
    passed here); ``first_guess`` (e.g. 0.9 high: Jensen's condition reaches 85-100 % of it)
    is tried after ``high`` to halve the bracket in one solve.
    """
    total, solves = [0.0], [0]

    def accepts(h):
        rate = d(h) if callable(d) else d
        if rate is not None and rate >= 1.0:
            return False, None
        cert = condition(loops, h, rate, **kwargs)
        total[0] += cert.solve_time
        solves[0] += 1
        return cert.feasible, cert

    h, best = bisect(accepts, 0.0, high, resolution, first_guess)
    if best is None:
        fail = condition(loops, 0.0, 0.0 if d is not None else None, **kwargs)
        fail.value, fail.feasible = 0.0, False
        fail.solve_time += total[0]
        return fail
    best.value = h
    best.solve_time = total[0]
    best.parameters.update({"resolution": resolution, "solves": solves[0]})
    return best


def largest_certified_delay_over_vertices(condition: Callable[..., Certificate], loops: list[ClosedLoop],
                                          d: float | Callable | None = 0.0, high: float = 2.0,
                                          resolution: float = 0.005, **kwargs) -> Certificate:
    """The delay bound certified for every vertex at once (one common functional).

    A joint solve costs far more than one per vertex (8 vertices: ~50x), so the joint
    bound is searched below the smallest single-vertex bound m (which it cannot exceed):
    m, then 0.95 m, 0.9 m, 0.8 m, ... until the joint LMIs are accepted.
    """
    singles = [largest_certified_delay(condition, [loop], d, high, resolution, **kwargs) for loop in loops]
    total = sum(c.solve_time for c in singles)
    smallest = min(c.value for c in singles)
    for factor in (1.0, 0.95, 0.9, 0.8, 0.6, 0.4, 0.2, 0.0):
        h = smallest * factor
        rate = d(h) if callable(d) else d
        cert = condition(loops, h, rate, **kwargs)
        total += cert.solve_time
        if cert.feasible:
            cert.value, cert.solve_time = h, total
            cert.parameters.update({"vertex_bounds": [c.value for c in singles], "below_smallest_vertex": factor})
            return cert
    cert.value, cert.feasible, cert.solve_time = 0.0, False, total
    return cert


def _block_diagonal(form, mode_mats: list[dict], groups, d) -> dict:
    """P, Q, R of system (2) of analysis/modal.py: each block gets its group's mode matrices."""
    n = form.S.shape[0] * form.m
    P, Q, R = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for group, mats in zip(groups, mode_mats):
        for block in group:
            sl = slice(block[0] * form.m, (block[-1] + 1) * form.m)
            P[sl, sl], R[sl, sl] = mats["P"], mats["R"][0]
            if d is not None:
                Q[sl, sl] = mats["Q"][0]
    return {"P": P, "Q": [Q], "R": [R]}


def modal_full_check(forms, h: float, d, mode_mats: list[dict], groups) -> tuple[float, float]:
    """(margin, eps): the reference LMIs of the whole platoon, system (2) of analysis/modal.py, at
    the block-diagonal matrices built from the mode certificates, for the largest eps in
    1e-1 .. 1e-14 at which they hold (the couplings are O(eps)); margin > 0 if none."""
    mats = _block_diagonal(forms[0], mode_mats, groups, d)
    margin = np.inf
    for k in range(1, 15):
        eps = 10.0 ** -k
        margin = reference_check([f.scaled_loop(eps) for f in forms], h, d, mats)
        if margin < 0:
            return margin, eps
    return margin, 0.0


def largest_modal_certified_delay(forms, d: float | Callable | None, high: float, resolution: float,
                                  mode_highs: list[float] | None = None) -> Certificate:
    """The reference bound for identical vehicles, one small LMI per distinct eigenvalue.

    forms: the modal forms (analysis/modal.py) of the loop or of every gain-box vertex, one
    coupling matrix. The bound is the smallest over the modes; the modes are taken in the
    order of their exact margins (``mode_highs``, which also bracket each search), and a mode
    is first tried at the bound found so far: one solve when it does not bind. Feasibility at
    h carries over to every smaller h (the LMI matrix grows with h, d(h) grows with h), so the
    last matrices of every mode are valid at the final bound, where the whole platoon's LMIs
    (system (2)) are checked at their block-diagonal assembly.
    """
    groups = forms[0].distinct()
    highs = list(mode_highs) if mode_highs is not None else [high] * len(groups)
    order = sorted(range(len(groups)), key=lambda g: highs[g])
    total, solves, bound = 0.0, 0, high
    found: dict[int, Certificate] = {}
    for g in order:
        loops = [f.mode_loop(groups[g][0]) for f in forms]
        top = min(bound, highs[g], high)
        cert = largest_certified_delay(reference_stability, loops, d, high=top, resolution=resolution,
                                       first_guess=0.9 * top)
        total += cert.solve_time
        solves += cert.parameters.get("solves", 1)
        if not cert.feasible:
            cert.value, cert.solve_time = 0.0, total
            cert.parameters.update({"decomposition": forms[0].method, "modes": len(groups), "solves": solves})
            return cert
        found[g] = cert
        bound = min(bound, cert.value)
    rate = d(bound) if callable(d) else d
    mode_mats = [found[g].matrices for g in range(len(groups))]
    margin, eps = modal_full_check(forms, bound, rate, mode_mats, groups)
    first = found[order[0]]
    params = {"h": bound, "d": rate, "vertices": len(forms), "delays": 1, "grouping": "single",
              "decomposition": forms[0].method, "modes": len(groups), "solves": solves,
              "resolution": resolution, "coupling_eps": eps, "full_check": "whole platoon, modal coordinates",
              "mode_bounds": [found[g].value for g in range(len(groups))]}
    mats = {"modes": [{"P": m["P"], "Q": m["Q"], "R": m["R"]} for m in mode_mats], "U": forms[0].U}
    return Certificate(REFERENCE, bound, bool(margin < 0), first.solver, first.status, float(margin), total,
                       mats, params, why=WHY_REFERENCE + "; per eigenvalue of the coupling (analysis/modal.py), "
                       "the whole platoon's LMIs checked in the modal coordinates")
