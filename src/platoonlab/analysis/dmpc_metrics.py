"""Metrics of a DMPC run (Yan et al. 2020; docs/dmpc.md): convergence times, solver
record, constraint violations, the cost decrease of Theorem 2.

Errors are the paper's, relative to the leader: x_i - x_des,i with x_des,i = x_0 - [d_i, 0, 0]
(d_i the desired distance to the leader). With several runs a time or a violation is its
worst over runs, a count the total over runs. Counts come from the controller's cumulative
vehicle records (exact whatever the recording period); n_k statistics and the terminal-mode
count from the recorded instants; solve times are wall-clock diagnostics.
"""

from __future__ import annotations

import numpy as np

QUANTITIES = ("position", "speed", "acceleration")


def convergence_time(time: np.ndarray, error: np.ndarray, tol: float) -> float | None:
    """Earliest t after which max_i |e_i| < tol for the rest of the run (None: not by the end).

    error: (R, M) errors of the followers at the recorded instants."""
    above = np.flatnonzero(np.abs(error).max(axis=1) >= tol)
    if above.size == 0:
        return float(time[0])
    if above[-1] == time.size - 1:
        return None
    return float(time[above[-1] + 1])


def tracking_errors(result, offset: np.ndarray) -> np.ndarray:
    """(R, B, n-1, 3) position, speed and acceleration errors of the followers to the leader."""
    x = result.states[..., :3]
    err = x[:, :, 1:] - x[:, :, :1]
    err[..., 0] += offset[1:]
    return err


def _excess(x: np.ndarray, lo, hi) -> float:
    if x.size == 0:
        return 0.0
    return float(max(0.0, np.max(lo - x), np.max(x - hi)))


def _worst(values: list):
    return None if any(v is None for v in values) else max(values)


def dmpc_metrics(result, model) -> dict:
    controller = model.controller
    p, spec = controller.p, controller.spec
    rec = result.vehicle_records
    R, B, n = result.position.shape
    err = tracking_errors(result, p.offset)
    tol = spec.convergence
    conv = {q: _worst([convergence_time(result.time, err[:, b, :, c], getattr(tol, q)) for b in range(B)])
            for c, q in enumerate(QUANTITIES)}
    last = lambda name: rec[name][-1, :, 1:]  # noqa: E731 - cumulative records at the end, (B, n-1)
    n_k = rec["dmpc_n_k"][:, :, 1]
    n_k = n_k[np.isfinite(n_k)]
    # Jerk on the optimization grid (the constraint (21e) is on a(k+1) - a(k), k in periods T).
    steps = np.rint(result.time / p.dt).astype(np.int64)
    on_grid = steps % p.every == 0
    regular = on_grid.sum() >= 2 and np.all(np.diff(steps[on_grid]) == p.every)
    accel = result.acceleration[on_grid][:, :, 1:]
    jerk = np.diff(accel, axis=0) / (1.0 if spec.jerk_per_step else p.every * p.dt)
    u = result.control[:, :, 1:]
    u_min, u_max = model.vehicles.u_min[1:], model.vehicles.u_max[1:]
    times = np.asarray(controller.solve_times)
    mode = rec["dmpc_mode"][on_grid][:, :, 1:]
    return {
        "convergence_time": conv,
        "convergence_tolerance": {q: getattr(tol, q) for q in QUANTITIES},
        "final_error_max": {q: float(np.abs(err[-1, ..., c]).max()) for c, q in enumerate(QUANTITIES)},
        "initial_error_max": {q: float(np.abs(err[0, ..., c]).max()) for c, q in enumerate(QUANTITIES)},
        "runs": B,
        "solves": int(last("dmpc_solves").sum()),
        "solver": controller.solver,
        "solver_outcomes": {f"{s}/{st}": c for (s, st), c in sorted(controller.outcomes.items())},
        "solve_time_median": float(np.median(times)) if times.size else None,
        "solve_time_p99": float(np.percentile(times, 99)) if times.size else None,
        "fallbacks": {"relaxed_terminal": int(last("dmpc_relaxed").sum()),
                      "shifted_plan": int(last("dmpc_shifted").sum()),
                      "terminal_law": int(last("dmpc_terminal_law").sum())},
        "rounds": int(rec["dmpc_rounds"][-1, :, 1].sum()),
        "delay_steps_max": int(n_k.max()) if n_k.size else None,
        "delay_steps_mean": float(n_k.mean()) if n_k.size else None,
        "stale_links": int(last("dmpc_stale").sum()),
        "constraint_violation_max": {
            "input": max(_excess(u[..., i], u_min[i], u_max[i]) for i in range(n - 1)),
            "speed": _excess(result.speed[:, :, 1:], *spec.speed),
            "acceleration": _excess(result.acceleration[:, :, 1:], *spec.accel),
            "jerk": _excess(jerk, *spec.jerk) if regular else None,
        },
        "terminal_mode_steps": int((mode == 1).sum()),
        "cost_increases": int(rec["dmpc_cost_increases"][-1, :, 1].sum()),
        "eps": [float(e) for e in p.eps[1:]],
    }
