"""The DMPC platoon of Yan et al. 2020, Algorithm 1 with the waiting mechanism (Section 3,
Figure 1), dual mode, on the linear model (9)-(10) or the nonlinear plant (:mod:`.plant`).

Optimization instants k_0 = 0, k_{r+1} = k_r + 1 + n_{k_r} (n_k from :mod:`.delays`; n_k = 0
every round is the delay-free algorithm). At an instant k each follower i:

* outside its terminal set Omega_i(eps_i): solves Problem 1 (21)-(22) with the assumed
  trajectories (23) and sends x*_i(.|k); applies u_i(k + p) = u*_i(k + p | k),
  p = 0..n_k (Algorithm 1, line 5; mode 0 at p = 0, mode 4 "stored plan" after);
* inside: applies the terminal law u_i = K_i x~_i + u_i,des (line 8) at every step until
  the next instant (it needs no communication), and sends its predicted terminal-law
  trajectory.

Assumed trajectories at the next instant k' = k + 1 + n_k (23): the trajectory x*(.|k)
received (or, for a stale link, the freshest one held) shifted to k', i.e. x^a(k' + p | k')
= x*(k' + p | k) while k' + p <= k + N, continued by the terminal law of that vehicle on
its linear model (so x^a(k'|k') = x*(k'|k), as in the paper, which on the nonlinear plant
differs from the measured x(k')). Desired trajectory: the leader's plan (constant speed,
so u_des = a_des = 0, eq. (16)), known 2N ahead (Remark 5), shifted by i d0.

A failed solve (Problem 1 infeasible: the terminal set out of reach within N steps, i.e.
Assumption 5 fails, or a solver failure) falls back, in this order, to: Problem 1 without
the terminal constraint (21f), keeping the constraints (21e) (mode 5, "relaxed_terminal";
no feasibility/stability guarantee of Theorems 1-2 for that step); the previous plan's
remaining inputs (mode 2, "shifted_plan"); the terminal law (mode 3, "terminal_law"). Each
is counted in ``fallback_kinds``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .delays import NoDelays
from .fast import FastFollowerProblem
from .model import DmpcVehicle
from .plant import LinearPlant
from .problem import Bounds, FollowerProblem, objective

SOLVERS = {"fast": FastFollowerProblem, "cvxpy": FollowerProblem}
from .terminal import terminal_ingredients  # noqa: E402

SOLVED, TERMINAL, SHIFTED, FALLBACK_LAW, STORED, RELAXED = 0, 1, 2, 3, 4, 5
RELAXED_EPS = float("inf")  # no terminal set: Problem 1 without (21f)
PAPER_DELAYS = [1.3, 1.0, 1.7, 1.1, 0.9, 1.5, 1.6, 1.2, 1.9, 0.9, 1.4, 1.8, 1.1, 1.2]  # eq. (34) [s]


@dataclass
class DmpcRun:
    time: np.ndarray  # (K+1,)
    states: np.ndarray  # (K+1, n, 3) leader first: p, v, a
    inputs: np.ndarray  # (K, n) applied u
    desired: np.ndarray  # (K+1, n, 3)
    mode: np.ndarray  # (K, n-1): 0 solved, 1 terminal law, 2 shifted plan, 3 fallback law, 4 stored plan,
    #                      5 relaxed (Problem 1 without the terminal constraint)
    fallbacks: int = 0
    solver: str = "fast"
    solve_time: np.ndarray | None = None  # (K, n-1) wall time of each solve [s], NaN if none
    outcomes: dict | None = None  # (solver, status) -> count, over all followers
    rounds: list = field(default_factory=list)  # (k, n_k, stale links) per optimization instant
    cost: np.ndarray | None = None  # (K, n-1) optimal cost (22) J*_i(k) at each solve, NaN otherwise
    plans: dict = field(default_factory=dict)  # (k, i) -> u*_i(.|k) (N,) of each successful solve
    fallback_kinds: dict = field(default_factory=dict)


def paper_example(steps: int = 100, jerk_per_step: bool = False, solver: str = "fast", delays=None,
                  plants=None) -> DmpcRun:
    """Section 5.1: 6 vehicles, each follower hears its predecessor and the leader (follower 1
    only the leader), T = 0.1 s, N = 20, d0 = 5 m. ``delays``: None (delay-free) or a
    :mod:`.delays` source such as ``SequenceDelays(PAPER_DELAYS, 0.1, 20)``."""
    varsigma = [0.5, 0.5, 0.6, 0.4, 0.2, 0.8]
    x0 = [np.array([25.0, 5.0, 0.0]), np.array([22.0, 6.0, 1.0]), np.array([17.0, 7.0, 0.0]),
          np.array([12.0, 3.0, 2.0]), np.array([3.0, 6.0, 1.0]), np.array([0.0, 2.0, 1.0])]
    neighbours = {1: [], 2: [1], 3: [2], 4: [3], 5: [4]}  # plus the leader through x_des
    return simulate_dmpc(varsigma, x0, neighbours, T=0.1, N=20, d0=5.0, steps=steps, eps=0.3,
                         Q=4 * np.eye(3), R=0.1, M=np.eye(3), Nw=0.1 * np.eye(3), a=0.01,
                         bounds=Bounds(), jerk_per_step=jerk_per_step, solver=solver, delays=delays, plants=plants)


def simulate_dmpc(varsigma, x0, neighbours, T, N, d0, steps, eps, Q, R, M, Nw, a, bounds, jerk_per_step=False,
                  solver: str = "fast", delays=None, plants=None, progress=None) -> DmpcRun:
    """``eps``: one value or a list per follower (index 0 = follower 1); ``a``: one a_ij or
    {i: [a_ij for j in neighbours[i]]}; ``plants``: None (the linear model) or {i: plant}."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {sorted(SOLVERS)}, not {solver!r}")
    Problem = SOLVERS[solver]
    delays = delays or NoDelays()
    n = len(varsigma)
    eps_of = {i: float(eps if np.isscalar(eps) else eps[i - 1]) for i in range(1, n)}
    weights = {i: ([float(a)] * len(neighbours[i]) if np.isscalar(a) else [float(w) for w in a[i]])
               for i in range(1, n)}
    vehicles = [DmpcVehicle(s) for s in varsigma]
    models = [v.discrete(T) for v in vehicles]
    terms = [terminal_ingredients(A, B, Q, np.array([[R]])) for A, B in models]
    plants = plants or {i: LinearPlant(vehicles[i], T) for i in range(1, n)}
    # Leader: plans ahead at constant speed (u_0 = a_0 = 0), known for 2N (Remark 5).
    horizon = steps + 3 * N + 2
    leader = np.zeros((horizon, 3))
    leader[0] = x0[0]
    A0 = models[0][0]
    for k in range(horizon - 1):
        leader[k + 1] = A0 @ leader[k]
    des = lambda i, k0, length: leader[k0:k0 + length].T - np.array([[i * d0], [0.0], [0.0]])  # noqa: E731
    offsets = {i: [np.array([(j - i) * d0, 0.0, 0.0]) for j in neighbours[i]] for i in range(1, n)}
    problems = {i: Problem(*models[i], terms[i].P, T, N, Q, R, M, Nw, weights[i], offsets[i], bounds, eps_of[i],
                           jerk_per_step) for i in range(1, n)}

    # The rollouts are 3-state recursions: in Python floats (numpy's per-call overhead on
    # 3-vectors would dominate the run), the same arithmetic as x(p+1) = A x(p) + B u.
    coeffs = {i: ([[float(v) for v in row] for row in models[i][0]], [float(v) for v in models[i][1][:, 0]],
                  [float(v) for v in terms[i].K[0]]) for i in range(1, n)}

    def rollout(i, x_start, k0, u_first=None, length=N):
        """Trajectory (3, length+1) from x_start at k0: the given inputs, then the terminal law."""
        (a0, a1, a2), (b0, b1, b2), (k0_, k1, k2) = coeffs[i]
        ref = des(i, k0, length + 1).T.tolist()  # x_des(k0 + p)
        n_first = 0 if u_first is None else len(u_first)
        p_, v_, acc = (float(v) for v in x_start)
        out = [(p_, v_, acc)]
        for p in range(length):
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

    def shifted(i, sent, k_new):
        """x^a_i(k_new + p | k_new), p = 0..N (23), from a trajectory ``sent`` = (gen, x (3, N+1))."""
        gen, traj = sent
        q = k_new - gen
        if q <= N:
            part = traj[:, q:]
            if part.shape[1] == N + 1:
                return part
            tail = rollout(i, part[:, -1], gen + N, length=N + 1 - part.shape[1])
            return np.hstack([part, tail[:, 1:]])
        return rollout(i, rollout(i, traj[:, -1], gen + N, length=q - N)[:, -1], k_new)

    def terminal_u(i, k, x):
        return float(terms[i].K[0] @ (x - des(i, k, 1)[:, 0]))

    states = np.zeros((steps + 1, n, 3))
    inputs = np.zeros((steps, n))
    desired = np.zeros((steps + 1, n, 3))
    mode = np.zeros((steps, n - 1), dtype=int)
    solve_time = np.full((steps, n - 1), np.nan)
    cost = np.full((steps, n - 1), np.nan)
    outcomes: dict = {}
    kinds = {"relaxed_terminal": 0, "shifted_plan": 0, "terminal_law": 0}
    relaxed: dict = {}  # follower -> Problem 1 without (21f), built on first need
    rounds, plans_log = [], {}
    states[0] = np.array(x0)
    # Before the first instant every vehicle is assumed to follow its terminal law (Assumption 5).
    sent = {i: (0, rollout(i, states[0, i], 0)) for i in range(1, n)}
    held = {i: {j: sent[j] for j in neighbours[i]} for i in range(1, n)}
    plan = {i: None for i in range(1, n)}  # (gen, inputs) applied until the next instant; None: terminal law
    next_sync, r, stale = 0, 0, frozenset()
    for k in range(steps):
        desired[k] = np.array([des(i, k, 1)[:, 0] for i in range(n)])
        if k == next_sync:
            # Information of the previous round has arrived (or is stale): assumed trajectories (23).
            own = {i: shifted(i, sent[i], k) for i in range(1, n)}
            for i in range(1, n):
                for j in neighbours[i]:
                    if (i, j) not in stale:
                        held[i][j] = sent[j]
            nb = {i: [shifted(j, held[i][j], k) for j in neighbours[i]] for i in range(1, n)}
            n_k, stale = delays.round(r)
            rounds.append((k, n_k, stale))
            r += 1
            next_sync = k + 1 + n_k
            new_sent = {}
            for i in range(1, n):
                x = states[k, i]
                e = x - desired[k, i]
                if e @ terms[i].P @ e <= eps_of[i] ** 2:
                    plan[i] = None
                    new_sent[i] = (k, rollout(i, x, k))
                    continue
                prob = problems[i]
                x_des = des(i, k, N + 1)
                sol = prob.solve(x, x_des, np.zeros(N), own[i], nb[i])
                solve_time[k, i - 1] = prob.solve_time
                key = (prob.solver, prob.status)
                outcomes[key] = outcomes.get(key, 0) + 1
                if sol is not None:
                    u_seq = np.asarray(sol[0], float)
                    traj = rollout(i, x, k, u_seq)
                    cost[k, i - 1] = objective(u_seq, traj, x_des, np.zeros(N + 1), own[i], nb[i], Q, R, M, Nw,
                                               weights[i], offsets[i], terms[i].P)
                    plan[i] = (k, u_seq)
                    plans_log[(k, i)] = u_seq
                    new_sent[i] = (k, traj)
                    continue
                if i not in relaxed:
                    relaxed[i] = Problem(*models[i], terms[i].P, T, N, Q, R, M, Nw, weights[i], offsets[i], bounds,
                                         RELAXED_EPS, jerk_per_step)
                sol = relaxed[i].solve(x, x_des, np.zeros(N), own[i], nb[i])
                solve_time[k, i - 1] += relaxed[i].solve_time
                key = (relaxed[i].solver + " (relaxed)", relaxed[i].status)
                outcomes[key] = outcomes.get(key, 0) + 1
                if sol is not None:
                    u_seq = np.asarray(sol[0], float)
                    plan[i] = (k, u_seq)
                    kinds["relaxed_terminal"] += 1
                    mode[k, i - 1] = -2
                    new_sent[i] = (k, rollout(i, x, k, u_seq))
                    continue
                old = plan[i]
                rest = [] if old is None else list(old[1][k - old[0]:])
                if rest:
                    plan[i] = (k, np.array(rest))
                    kinds["shifted_plan"] += 1
                else:
                    plan[i] = None
                    kinds["terminal_law"] += 1
                mode[k, i - 1] = -1  # marked as a fallback below
                new_sent[i] = (k, rollout(i, x, k, rest))
            sent = new_sent
        for i in range(1, n):
            x = states[k, i]
            p = plan[i]
            fallback = mode[k, i - 1] == -1
            if mode[k, i - 1] == -2:
                u = float(p[1][0])
                mode[k, i - 1] = RELAXED
            elif p is not None and k - p[0] < len(p[1]):
                u = float(p[1][k - p[0]])
                mode[k, i - 1] = SHIFTED if fallback else (SOLVED if k == p[0] else STORED)
            else:
                u = terminal_u(i, k, x)
                mode[k, i - 1] = FALLBACK_LAW if fallback else TERMINAL
            inputs[k, i] = u
        states[k + 1, 0] = leader[k + 1]
        for i in range(1, n):
            states[k + 1, i] = plants[i].step(states[k, i], inputs[k, i])
        if progress is not None:
            progress(k + 1)
    desired[steps] = np.array([des(i, steps, 1)[:, 0] for i in range(n)])
    fallbacks = sum(kinds.values())
    return DmpcRun(np.arange(steps + 1) * T, states, inputs, desired, mode, fallbacks, solver, solve_time, outcomes,
                   rounds, cost, plans_log, kinds)
