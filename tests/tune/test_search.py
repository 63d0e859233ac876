"""The search's objectives on a small platoon: each does what it says against the scenario's gains,
and the Pareto front is non-dominated."""

import math

import pytest

from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
from platoonlab.tune.families import choose, family_of
from platoonlab.tune.objectives import LeaderProfile, Problem
from platoonlab.tune.search import optimize, pareto

SETS = ["platoon.followers=3"]


def _problem(objective, constraints=("string-stable", "tracking")):
    loaded = load("lpf-trapezoid", SETS)
    model = build_model(loaded)
    family = family_of(loaded, model)
    problem = Problem(family, choose(family, None, None), objective, tuple(constraints), 0.15,
                      profile=LeaderProfile(model))
    original = problem.measure(family.initial())
    problem.tracking_limit = original["tracking"]
    return problem, original


@pytest.mark.parametrize("objective, key", [("string", "peak"), ("tracking", "tracking")])
def test_an_objective_improves_on_the_scenario_gains(objective, key):
    problem, original = _problem(objective, constraints=())
    best = optimize(problem, budget=1e9, maxiter=15)["best"]  # stopped by maxiter: deterministic
    assert problem.violation(best) == 0 and best[key] < original[key]


def test_pareto_front_is_non_dominated_and_spans_the_trade_off():
    problem, _ = _problem("pareto")
    search = pareto(problem, budget=1e9, levels=8, maxiter=8, popsize=6)  # stopped by maxiter: deterministic
    front = search["front"]
    assert len(front) >= 5
    for a in front:
        assert problem.violation(a) == 0 and a["peak"] <= 1.0 + 1e-9
        for b in search["trials"]:
            if problem.violation(b) == 0 and math.isfinite(b["peak"]):  # nothing strictly better on both
                assert not (problem.delay_of(b) > problem.delay_of(a) + 1e-12 and b["peak"] < a["peak"] - 1e-9)
    delays = [problem.delay_of(t) for t in front]
    peaks = [t["peak"] for t in front]
    assert delays == sorted(delays) and peaks == sorted(peaks)  # more delay costs amplification
