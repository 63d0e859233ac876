"""Solving LMIs through cvxpy, and the independent check every certificate must pass.

Solvers (the ``[lmi]`` extra): MOSEK when installed, else Clarabel; SCS as the fallback
when the first one fails (a solver error, or a status that is neither a solution nor
infeasible / infeasible_inaccurate). A
solver's word is never taken: a certificate is accepted only when the eigenvalues of
every LMI, recomputed with numpy at the returned matrices (in the condition's original,
not the Schur-complemented form), are negative; the largest one is the stated margin.

A solve runs in a forked child while the caller waits on a pipe in short slices: a
signal handler runs only when the main thread executes Python, so a solve called directly
let SIGTERM and Ctrl-C wait for it (47 min on a per-link LMI of dimension 294, issue 27).
Interrupted, the child is killed and reaped at once. (A thread is not enough: a solver's
thread still running when the interpreter exits aborts it, Clarabel's "FATAL: exception not
rethrown".) The problem is compiled in the caller first, so a child only solves. Small
problems (at most IN_PROCESS scalar variables: a solve well under a second) are solved in
process: a fork costs more than they do (the modal LMIs of lpf-trapezoid: 1.5-2.1 s in
process, 3.8-5.6 s forked).
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

SOLVED = ("optimal", "optimal_inaccurate")
IN_PROCESS = 300  # scalar decision variables: 147 (per-link, 2 followers) solve in 0.2 s here
INFEASIBLE = ("infeasible", "infeasible_inaccurate")


@dataclass
class Certificate:
    condition: str  # e.g. "theorem 1 (as transcribed, ...)", "reference (Jensen LK)"
    value: float  # the certified delay bound tau* [s] or attenuation gamma
    feasible: bool  # accepted: solved and the independent check holds
    solver: str
    status: str
    margin: float  # largest eigenvalue over the LMIs at the solution (< 0: they hold)
    solve_time: float = 0.0  # [s], all solves of the search
    matrices: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    sound: bool = True  # a proven condition (its derivation holds); the seed's printed theorems: False
    why: str = ""  # the reason for ``sound``, written into certificate.json

    def summary(self) -> dict:
        """``accepted``: a certificate, i.e. sound and its LMIs checked; ``lmis_hold``: the LMIs
        alone passed the independent check (all a printed, unsound condition can show)."""
        return {"condition": self.condition, "value": self.value, "sound": bool(self.sound), "why": self.why,
                "accepted": bool(self.feasible and self.sound), "lmis_hold": bool(self.feasible),
                "solver": self.solver, "status": self.status, "margin": self.margin,
                "solve_time": self.solve_time, "parameters": self.parameters}


def solver_chain(requested: str | None = None) -> list[str]:
    import cvxpy as cp

    installed = cp.installed_solvers()
    if requested:
        if requested.upper() not in installed:
            raise ValueError(f"solver {requested} is not installed (have: {', '.join(installed)})")
        return [requested.upper()]
    first = "MOSEK" if "MOSEK" in installed else "CLARABEL"
    return [s for s in (first, "SCS") if s in installed]


def solve(problem, requested: str | None = None) -> tuple[str, str, float]:
    """Solve a cvxpy problem along the solver chain: (solver, status, seconds)."""
    import cvxpy as cp

    start = time.perf_counter()
    status, used = "not solved", "none"
    for name in solver_chain(requested):
        used = name
        try:
            if sum(v.size for v in problem.variables()) <= IN_PROCESS:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # accuracy notes: the independent check decides
                    problem.solve(solver=name)
                status = str(problem.status)
            else:
                status = solve_in_child(problem, name)
        except cp.error.SolverError as exc:
            status = f"solver error: {exc}".splitlines()[0]
            continue
        if status in SOLVED or status in INFEASIBLE:
            # infeasible_inaccurate is taken as infeasible, not sent on to SCS (~3 s each): the
            # caller's independent check still decides if a point came back, and a rejection
            # can only lower a bisection's bound, never make it unsound.
            break
    return used, status, time.perf_counter() - start


def solve_in_child(problem, solver: str, slice_s: float = 0.05) -> str:
    """problem.solve(solver=...) in a forked child, its variables' values copied back; the status.
    Waited for in slices of ``slice_s`` so that the caller's signal handlers run; any exception
    on the way (the handlers' included) kills the child first. A SolverError is re-raised."""
    import cvxpy as cp

    try:  # compiled here (Python: interruptible) and kept in the problem's cache for the child
        problem.get_problem_data(solver)
    except cp.error.SolverError:
        pass  # the child raises it again, where it is reported like any solver error
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: solve, hand back, leave without running the parent's exit handlers
        code = 0
        try:
            os.close(read)
            for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                signal.signal(s, signal.SIG_DFL)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # accuracy notes: the independent check decides
                    problem.solve(solver=solver)
                payload = ("solved", str(problem.status), [v.value for v in problem.variables()])
            except cp.error.SolverError as exc:
                payload = ("solver error", str(exc), None)
            data = pickle.dumps(payload)
            with os.fdopen(write, "wb") as pipe:
                pipe.write(data)
        except BaseException:  # noqa: BLE001 - the parent sees an empty answer
            code = 1
        finally:
            os._exit(code)
    os.close(write)
    chunks = []
    try:
        with os.fdopen(read, "rb") as pipe:
            while True:
                ready, _, _ = select.select([pipe], [], [], slice_s)
                if ready:
                    chunk = os.read(pipe.fileno(), 1 << 20)
                    if not chunk:
                        break
                    chunks.append(chunk)
    except BaseException:
        os.kill(pid, signal.SIGKILL)
        raise
    finally:
        os.waitpid(pid, 0)
    if not chunks:
        raise cp.error.SolverError(f"{solver}: the solving process ended without an answer")
    kind, status, values = pickle.loads(b"".join(chunks))
    if kind == "solver error":
        raise cp.error.SolverError(status)
    for variable, value in zip(problem.variables(), values):
        variable.value = value
    return status


def largest_eigenvalue(matrices) -> float:
    """max over the matrices of lambda_max of their symmetric part (< 0: all negative definite)."""
    return float(max(np.linalg.eigvalsh((M + M.T) / 2).max() for M in matrices))


def bisect(accepts, low: float, high: float, resolution: float, first_guess: float | None = None):
    """Largest x in [low, high] with accepts(x) -> (bool, result); stability assumed lost once.

    Returns (x, result of the last accepted call, or None), x = low if nothing is accepted.
    ``first_guess`` in (low, high), tried after ``high``, narrows the bracket from one side.
    """
    best = None
    ok, result = accepts(high)
    if ok:
        return high, result
    if first_guess is not None and low < first_guess < high and high - low > resolution:
        ok, result = accepts(first_guess)
        if ok:
            low, best = first_guess, result
        else:
            high = first_guess
    if best is None:  # low itself not yet known to be accepted
        ok, result = accepts(low)
        if not ok:
            return low, None
        best = result
    while high - low > resolution:
        mid = 0.5 * (low + high)
        ok, result = accepts(mid)
        if ok:
            low, best = mid, result
        else:
            high = mid
    return low, best
