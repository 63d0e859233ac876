"""The delay-free DMPC platoon of Yan et al. 2020 (Algorithm 1 with n_k = 0), on the
linearized model: dual mode (Problem 1 outside the terminal set, u = K x~ + u_des inside),
assumed trajectories (23) exchanged every step, a failed solve falling back to the shifted
previous plan, then to K x~ + u_des (counted).

``solver="fast"`` (default) solves Problem 1 with :class:`.fast.FastFollowerProblem`
(condensed QP, DAQP, exact terminal set), ``solver="cvxpy"`` with the cvxpy/Clarabel
reference :class:`.problem.FollowerProblem`. The run records each solve's wall time and
the solvers' outcomes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fast import FastFollowerProblem
from .model import DmpcVehicle
from .problem import Bounds, FollowerProblem

SOLVERS = {"fast": FastFollowerProblem, "cvxpy": FollowerProblem}
from .terminal import terminal_ingredients


@dataclass
class DmpcRun:
    time: np.ndarray  # (K+1,)
    states: np.ndarray  # (K+1, n, 3) leader first: p, v, a
    inputs: np.ndarray  # (K, n) applied u
    desired: np.ndarray  # (K+1, n, 3)
    mode: np.ndarray  # (K, n-1): 0 solved, 1 terminal law, 2 shifted plan, 3 fallback law
    fallbacks: int = 0
    solver: str = "fast"
    solve_time: np.ndarray | None = None  # (K, n-1) wall time of each solve [s], NaN if none
    outcomes: dict | None = None  # (solver, status) -> count, over all followers


def paper_example(steps: int = 100, jerk_per_step: bool = False, solver: str = "fast") -> DmpcRun:
    """Section 5.1: 6 vehicles, L-P-F-like topology, T = 0.1 s, N = 20, d0 = 5 m (no delays)."""
    varsigma = [0.5, 0.5, 0.6, 0.4, 0.2, 0.8]
    x0 = [np.array([25.0, 5.0, 0.0]), np.array([22.0, 6.0, 1.0]), np.array([17.0, 7.0, 0.0]),
          np.array([12.0, 3.0, 2.0]), np.array([3.0, 6.0, 1.0]), np.array([0.0, 2.0, 1.0])]
    neighbours = {1: [], 2: [1], 3: [2], 4: [3], 5: [4]}  # plus the leader through x_des
    return simulate_dmpc(varsigma, x0, neighbours, T=0.1, N=20, d0=5.0, steps=steps, eps=0.3,
                         Q=4 * np.eye(3), R=0.1, M=np.eye(3), Nw=0.1 * np.eye(3), a=0.01,
                         bounds=Bounds(), jerk_per_step=jerk_per_step, solver=solver)


def simulate_dmpc(varsigma, x0, neighbours, T, N, d0, steps, eps, Q, R, M, Nw, a, bounds, jerk_per_step=False,
                  solver: str = "fast"):
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {sorted(SOLVERS)}, not {solver!r}")
    Problem = SOLVERS[solver]
    n = len(varsigma)
    models = [DmpcVehicle(s).discrete(T) for s in varsigma]
    terms = [terminal_ingredients(A, B, Q, np.array([[R]])) for A, B in models]
    # Leader: plans ahead at constant speed (u_0 = a_0 = 0), known for 2N (Remark 5).
    horizon = steps + 2 * N + 2
    leader = np.zeros((horizon, 3))
    leader[0] = x0[0]
    A0 = models[0][0]
    for k in range(horizon - 1):
        leader[k + 1] = A0 @ leader[k]
    des = lambda i, k0, length: leader[k0:k0 + length].T - np.array([[i * d0], [0.0], [0.0]])  # noqa: E731
    problems = {}
    for i in range(1, n):
        A, B = models[i]
        offs = [np.array([(j - i) * d0, 0.0, 0.0]) for j in neighbours[i]]
        problems[i] = Problem(A, B, terms[i].P, T, N, Q, R, M, Nw, [a] * len(offs), offs, bounds, eps,
                                      jerk_per_step)

    # The rollouts are 3-state recursions: in Python floats (numpy's per-call overhead on
    # 3-vectors would dominate the run), the same arithmetic as x(p+1) = A x(p) + B u.
    coeffs = {i: ([[float(v) for v in row] for row in models[i][0]], [float(v) for v in models[i][1][:, 0]],
                  [float(v) for v in terms[i].K[0]]) for i in range(1, n)}

    def rollout(i, x_start, k0, u_first=None):
        """Trajectory (3, N+1) from x_start: the given inputs, then the terminal law."""
        (a0, a1, a2), (b0, b1, b2), (k0_, k1, k2) = coeffs[i]
        ref = des(i, k0, N + 1).T.tolist()  # x_des(k0 + p), p = 0..N
        n_first = 0 if u_first is None else len(u_first)
        p_, v_, acc = (float(v) for v in x_start)
        out = [(p_, v_, acc)]
        for p in range(N):
            if p < n_first:
                u = float(u_first[p])
            else:
                r = ref[p]
                u = k0_ * (p_ - r[0]) + k1 * (v_ - r[1]) + k2 * (acc - r[2])  # u_des = 0 (leader u0 = a0 = 0)
            p_, v_, acc = (a0[0] * p_ + a0[1] * v_ + a0[2] * acc + b0 * u,
                           a1[0] * p_ + a1[1] * v_ + a1[2] * acc + b1 * u,
                           a2[0] * p_ + a2[1] * v_ + a2[2] * acc + b2 * u)
            out.append((p_, v_, acc))
        return np.array(out).T

    states = np.zeros((steps + 1, n, 3))
    inputs = np.zeros((steps, n))
    desired = np.zeros((steps + 1, n, 3))
    mode = np.zeros((steps, n - 1), dtype=int)
    solve_time = np.full((steps, n - 1), np.nan)
    outcomes: dict = {}
    states[0] = np.array(x0)
    plans = {i: None for i in range(1, n)}  # last optimal input sequences
    assumed = {i: rollout(i, states[0, i], 0) for i in range(1, n)}
    fallbacks = 0
    for k in range(steps):
        desired[k] = np.array([des(i, k, 1)[:, 0] for i in range(n)])
        new_plans, new_traj = {}, {}
        for i in range(1, n):
            x = states[k, i]
            e = x - desired[k, i]
            if e @ terms[i].P @ e <= eps * eps:
                u = float((terms[i].K @ e)[0])
                mode[k, i - 1] = 1
                new_plans[i] = None
                new_traj[i] = rollout(i, x, k)
            else:
                prob = problems[i]
                sol = prob.solve(x, des(i, k, N + 1), np.zeros(N), assumed[i], [assumed[j] for j in neighbours[i]])
                solve_time[k, i - 1] = prob.solve_time
                key = (prob.solver, prob.status)
                outcomes[key] = outcomes.get(key, 0) + 1
                if sol is not None:
                    u_seq, traj = sol
                    u = float(u_seq[0])
                    new_plans[i], new_traj[i] = u_seq, traj
                elif plans[i] is not None:
                    u_seq = np.concatenate([plans[i][1:], [0.0]])
                    u = float(u_seq[0])
                    new_plans[i], new_traj[i] = u_seq, rollout(i, x, k, u_seq[:-1])
                    mode[k, i - 1] = 2
                    fallbacks += 1
                else:
                    u = float((terms[i].K @ e)[0])
                    new_plans[i], new_traj[i] = None, rollout(i, x, k)
                    mode[k, i - 1] = 3
                    fallbacks += 1
            inputs[k, i] = u
        for i in range(n):
            A, B = models[i]
            states[k + 1, i] = A @ states[k, i] + (B * inputs[k, i]).ravel()
        # Assumed trajectories for k + 1 (23): the optimal plan shifted, closed by the terminal law.
        for i in range(1, n):
            seq = None if new_plans[i] is None else new_plans[i][1:]
            assumed[i] = rollout(i, states[k + 1, i], k + 1, seq)
        plans = new_plans
    desired[steps] = np.array([des(i, steps, 1)[:, 0] for i in range(n)])
    return DmpcRun(np.arange(steps + 1) * T, states, inputs, desired, mode, fallbacks, solver, solve_time, outcomes)
