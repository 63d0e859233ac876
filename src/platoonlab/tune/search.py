"""The search: scipy.optimize.differential_evolution over the parameters' box, every trial kept.

- delay-margin, string, tracking: one run of differential evolution on the score
  (objectives.py; infeasible trials penalized), the scenario's gains in its first population,
  without the gradient polish (the scores have kinks where the binding follower or crossing
  changes).
- pareto: the epsilon-constraint method, one differential evolution per amplification
  bound eps_k on the peak: maximize the delay subject to peak <= eps_k (eps_k spread over
  [eps_min, 1]); the front is the non-dominated set of every trial of every run.
- budget [s]: wall time; differential evolution stops at the generation it is exceeded
  (its callback), the Pareto runs share it equally.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import differential_evolution

from .objectives import PENALTY, Problem


class _Recorder:
    def __init__(self, problem: Problem, score, deadline: float):
        self.problem, self.score, self.deadline = problem, score, deadline
        self.trials: list[dict] = []

    def __call__(self, x) -> float:
        trial = self.problem.measure(self.problem.values(x))
        trial["x"] = [float(v) for v in x]
        value = self.score(trial)
        trial["score"] = value
        self.trials.append(trial)
        return value

    def stop(self, *args, **kwargs) -> bool:
        return time.perf_counter() > self.deadline


def _run(problem: Problem, score, budget: float, seed: int, maxiter: int, popsize: int, x0=None):
    rec = _Recorder(problem, score, time.perf_counter() + budget)
    bounds = [(p.low, p.high) for p in problem.parameters]
    if x0 is not None:
        x0 = np.clip(x0, [b[0] for b in bounds], [b[1] for b in bounds])
    result = differential_evolution(rec, bounds, seed=seed, maxiter=maxiter, popsize=popsize, tol=1e-6,
                                    polish=False, init="sobol", x0=x0, callback=rec.stop, updating="deferred")
    return result, rec.trials


def optimize(problem: Problem, budget: float, seed: int = 0, maxiter: int = 60, popsize: int = 10) -> dict:
    """Trials, the best trial and the optimizer's record for one objective."""
    start = time.perf_counter()
    x0 = np.array([p.initial for p in problem.parameters])
    result, trials = _run(problem, problem.score, budget, seed, maxiter, popsize, x0)
    best = min(trials, key=lambda t: t["score"])
    return {"trials": trials, "best": best, "optimizer": _record(result, start)}


def _record(result, start) -> dict:
    return {"method": "scipy.optimize.differential_evolution", "message": str(result.message),
            "iterations": int(result.nit), "evaluations": int(result.nfev), "wall": time.perf_counter() - start}


def pareto(problem: Problem, budget: float, levels: int = 24, seed: int = 0, maxiter: int = 25,
           popsize: int = 8) -> dict:
    """The (delay, peak) front by epsilon constraints on the peak (module docstring)."""
    start = time.perf_counter()
    x0 = np.array([p.initial for p in problem.parameters])
    probe = problem.measure(problem.values(x0))
    floor = 0.3 if not math.isfinite(probe["peak"]) else min(0.3, probe["peak"])
    eps = np.linspace(floor, 1.0, levels)
    trials, runs = [], []
    for k, bound in enumerate(eps):
        def score(trial, bound=bound):
            v = problem.violation(trial)
            over = max(trial["peak"] - bound, 0.0) if math.isfinite(trial["peak"]) else 10.0
            base = -problem.delay_of(trial)
            return base + (PENALTY + v + over if (v > 0 or over > 0) else 0.0)

        remaining = budget - (time.perf_counter() - start)
        share = remaining / (levels - k)
        result, mine = _run(problem, score, share, seed + k, maxiter, popsize, x0)
        for t in mine:
            t["pareto_bound"] = float(bound)
        trials += mine
        runs.append({"bound": float(bound), **_record(result, time.perf_counter())})
    front = front_of(problem, trials)
    return {"trials": trials, "front": front, "optimizer": {"method": "epsilon-constraint, "
            "scipy.optimize.differential_evolution per bound", "levels": levels, "runs": runs,
            "wall": time.perf_counter() - start}}


def front_of(problem: Problem, trials: list[dict]) -> list[dict]:
    """Non-dominated feasible trials: larger delay, smaller peak (sorted by delay)."""
    ok = [t for t in trials if problem.violation(t) == 0 and math.isfinite(t["peak"])]
    points = sorted(ok, key=lambda t: (-problem.delay_of(t), t["peak"]))
    front, best_peak = [], math.inf
    for t in points:  # by decreasing delay: keep each that lowers the peak
        if t["peak"] < best_peak - 1e-9:
            front.append(t)
            best_peak = t["peak"]
    return front[::-1]
