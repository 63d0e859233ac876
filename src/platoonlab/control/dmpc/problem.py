"""The DMPC problem of Yan et al. 2020, Problem 1 (21)-(22), solved with cvxpy (the
reference solver path; the fast path is :mod:`.fast`, tested against this one).

For follower i at time k, over the horizon p = 0..N-1, with the desired trajectory
x_des (the leader's plan shifted by i d0) and u_des (16), its own assumed trajectory x^a_i
and its neighbours' x^a_j (23), and d_ij = [(j - i) d0, 0, 0]^T:

    min  sum_p ||x(p) - x_des(p)||_Q^2 + R (u(p) - u_des(p))^2 + ||x(p) - x^a_i(p)||_M^2
               + sum_j a_ij ||x(p) - x^a_j(p) - d_ij||_N^2  +  ||x(N) - x_des(N)||_P^2
    s.t. x(p+1) = A x(p) + B u(p),  x(0) = x_i(k),
         u in [u_min, u_max], v in [v_min, v_max], a in [a_min, a_max],
         jerk (a(p+1) - a(p)) / T in [j_min, j_max],
         ||x(N) - x_des(N)||_P^2 <= eps^2          (the terminal set, exactly: an SOC)

built once with cvxpy Parameters (DPP), so each solve only updates data. After each
solve, ``solver``, ``status`` (cvxpy's), ``iterations`` and ``solve_time`` (wall time of
the call, cvxpy's canonicalization included [s]) describe it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Bounds:
    u: tuple[float, float] = (-25.0, 25.0)
    v: tuple[float, float] = (0.0, 8.0)
    a: tuple[float, float] = (-6.0, 6.0)
    jerk: tuple[float, float] = (-3.0, 3.0)  # on (a(p+1) - a(p)) / T unless per_step


class FollowerProblem:
    def __init__(self, A, B, P, T: float, N: int, Q, R: float, M, Nw, weights: list[float], offsets: list,
                 bounds: Bounds, eps: float, jerk_per_step: bool = False):
        import cvxpy as cp

        self.cp = cp
        self.N = N
        x = cp.Variable((3, N + 1))
        u = cp.Variable(N)
        self.x0 = cp.Parameter(3)
        self.x_des = cp.Parameter((3, N + 1))
        self.u_des = cp.Parameter(N)
        self.x_own = cp.Parameter((3, N + 1))
        self.x_nb = [cp.Parameter((3, N + 1)) for _ in weights]
        cost = 0
        for p in range(N):
            cost += cp.quad_form(x[:, p] - self.x_des[:, p], Q) + R * cp.square(u[p] - self.u_des[p])
            cost += cp.quad_form(x[:, p] - self.x_own[:, p], M)
            for w, par, d in zip(weights, self.x_nb, offsets):
                cost += w * cp.quad_form(x[:, p] - par[:, p] - d, Nw)
        terminal = x[:, N] - self.x_des[:, N]
        L = np.linalg.cholesky(P)  # ||e||_P = ||L^T e||
        cost += cp.sum_squares(L.T @ terminal)
        jerk_scale = 1.0 if jerk_per_step else T
        cons = [x[:, 0] == self.x0, x[:, 1:] == A @ x[:, :-1] + B @ cp.reshape(u, (1, N), order="C"),
                u >= bounds.u[0], u <= bounds.u[1],
                x[1, 1:] >= bounds.v[0], x[1, 1:] <= bounds.v[1],
                x[2, 1:] >= bounds.a[0], x[2, 1:] <= bounds.a[1],
                x[2, 1:] - x[2, :-1] >= bounds.jerk[0] * jerk_scale, x[2, 1:] - x[2, :-1] <= bounds.jerk[1] * jerk_scale]
        if np.isfinite(eps):  # eps = inf: Problem 1 without the terminal constraint (21f)
            cons.append(cp.norm(L.T @ terminal) <= eps)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        self.x, self.u = x, u
        self.solver, self.status, self.iterations, self.solve_time = None, None, 0, float("nan")

    def solve(self, x0, x_des, u_des, x_own, x_neighbours, solver: str = "CLARABEL", **options):
        """Return (u (N,), x (3, N+1)) or None if the solve failed (infeasible, error).

        ``options`` go to the solver (e.g. Clarabel's tol_gap_abs, tol_gap_rel, tol_feas)."""
        start = time.perf_counter()
        self.solver = f"cvxpy-{solver.lower()}"
        try:
            return self._solve(x0, x_des, u_des, x_own, x_neighbours, solver, options)
        finally:
            self.solve_time = time.perf_counter() - start

    def _solve(self, x0, x_des, u_des, x_own, x_neighbours, solver, options):
        self.x0.value, self.x_des.value, self.u_des.value, self.x_own.value = x0, x_des, u_des, x_own
        for par, value in zip(self.x_nb, x_neighbours):
            par.value = value
        try:
            self.problem.solve(solver=solver, **options)
        except self.cp.error.SolverError:
            self.status, self.iterations = "solver_error", 0
            return None
        self.status = self.problem.status
        stats = self.problem.solver_stats
        self.iterations = int(stats.num_iters) if stats is not None and stats.num_iters is not None else 0
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.u.value is None:
            return None
        return np.asarray(self.u.value).ravel(), np.asarray(self.x.value)


def objective(u, x, x_des, u_des, x_own, x_nb, Q, R: float, M, Nw, weights, offsets, P) -> float:
    """The cost (22) of a trajectory (u (N,), x (3, N+1)), evaluated directly from the data."""
    N = len(u)
    e = x[:, :N] - x_des[:, :N]
    own = x[:, :N] - x_own[:, :N]
    J = float(np.einsum("ip,ij,jp->", e, Q, e) + R * np.sum((np.asarray(u) - u_des[:N]) ** 2)
              + np.einsum("ip,ij,jp->", own, M, own))
    for w, xj, d in zip(weights, x_nb, offsets):
        g = x[:, :N] - xj[:, :N] - np.asarray(d, float)[:, None]
        J += w * float(np.einsum("ip,ij,jp->", g, Nw, g))
    eN = x[:, N] - x_des[:, N]
    return J + float(eN @ P @ eN)
