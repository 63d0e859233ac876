"""Metrics of a DMPC run: convergence times, solver record, constraint violations, Theorem 2."""

from __future__ import annotations

import numpy as np

from ..control.dmpc.simulate import DmpcRun

QUANTITIES = ("position", "speed", "acceleration")


def convergence_time(time: np.ndarray, error: np.ndarray, tol: float) -> float | None:
    """Earliest t after which max_i |e_i| < tol for the rest of the run (None: not by the end).

    ``error``: (K+1, n) followers' errors."""
    above = np.flatnonzero(np.abs(error).max(axis=1) >= tol)
    if above.size == 0:
        return float(time[0])
    if above[-1] == time.size - 1:
        return None
    return float(time[above[-1] + 1])


def delta_a(run: DmpcRun) -> np.ndarray:
    """a(k+1) - a(k) of the followers, (K, n-1)."""
    return np.diff(run.states[:, 1:, 2], axis=0)


def violations(run: DmpcRun, bounds, jerk_per_step: bool, T: float) -> dict:
    """Largest excess over each bound (0 if none) of the applied inputs, states and jerks."""
    def excess(x, lo, hi):
        return float(max(0.0, lo - x.min(), x.max() - hi)) if x.size else 0.0

    x = run.states[1:, 1:]
    jerk = delta_a(run) / (1.0 if jerk_per_step else T)
    return {"input": excess(run.inputs[:, 1:], *bounds.u), "speed": excess(x[..., 1], *bounds.v),
            "acceleration": excess(x[..., 2], *bounds.a), "jerk": excess(jerk, *bounds.jerk)}


def cost_increases(run: DmpcRun) -> int:
    """Theorem 2: the number of consecutive optimization instants at which the sum of the
    optimal costs of the followers that solved at both rose."""
    ks = [k for k, _, _ in run.rounds]
    J = run.cost[ks]
    count = 0
    for r in range(len(ks) - 1):
        both = np.isfinite(J[r]) & np.isfinite(J[r + 1])
        if both.any() and J[r + 1][both].sum() > J[r][both].sum():
            count += 1
    return count


def dmpc_metrics(run: DmpcRun, sc, eps: list[float]) -> dict:
    err = run.states[:, 1:] - run.desired[:, 1:]
    tol = sc.convergence
    conv = {q: convergence_time(run.time, err[..., c], getattr(tol, q)) for c, q in enumerate(QUANTITIES)}
    solved = run.solve_time[np.isfinite(run.solve_time)]
    delays = np.array([n for _, n, _ in run.rounds])
    b = sc.bounds
    from ..control.dmpc.problem import Bounds

    bounds = Bounds(u=tuple(b.u), v=tuple(b.v), a=tuple(b.a), jerk=tuple(b.jerk))
    return {
        "convergence_time": conv,
        "convergence_tolerance": {q: getattr(tol, q) for q in QUANTITIES},
        "final_error_max": {q: float(np.abs(err[-1, :, c]).max()) for c, q in enumerate(QUANTITIES)},
        "initial_error_max": {q: float(np.abs(err[0, :, c]).max()) for c, q in enumerate(QUANTITIES)},
        "solves": int(solved.size),
        "solver": run.solver,
        "solver_outcomes": {f"{s}/{st}": c for (s, st), c in sorted(run.outcomes.items())},
        "solve_time_median": float(np.median(solved)) if solved.size else None,
        "solve_time_p99": float(np.percentile(solved, 99)) if solved.size else None,
        "fallbacks": dict(run.fallback_kinds),
        "rounds": len(run.rounds),
        "delay_steps_max": int(delays.max()),
        "delay_steps_mean": float(delays.mean()),
        "stale_links": int(sum(len(s) for _, _, s in run.rounds)),
        "constraint_violation_max": violations(run, bounds, b.jerk_per_step, sc.T),
        "terminal_mode_steps": int((run.mode == 1).sum()),
        "cost_increases": cost_increases(run),
        "eps": [float(e) for e in eps],
    }
