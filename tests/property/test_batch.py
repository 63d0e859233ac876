"""Monte Carlo batches: a batch of K runs equals K single runs; same seed, same numbers."""


import numpy as np
import pytest

from platoonlab.engine import simulate
from platoonlab.core.rng import RunKey
from tests.helpers import model_of, run, scenario

RANDOM = {"network.loss": {"type": "gilbert-elliott", "p": 0.1, "r": 0.3, "loss_good": 0.05},
          "network.latency": {"type": "uniform", "low": 0.0, "high": 0.2},
          "platoon.initial": {"position_error": [1.0, 0.0, -1.0]}, "simulation.duration": 15.0}


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_a_batch_of_k_runs_equals_k_single_runs(engine):
    data = scenario(runs=4, **RANDOM, **{"simulation.engine": engine})
    batch = run(data)
    model = model_of(data)
    assert not np.array_equal(batch.position[:, 0], batch.position[:, 1])  # replicas differ
    for b in range(4):
        single = simulate(model, [RunKey(data["seed"], b)])
        for name in ("position", "speed", "acceleration", "control", "age"):
            np.testing.assert_array_equal(getattr(single, name)[:, 0], getattr(batch, name)[:, b], err_msg=name)
        np.testing.assert_array_equal(single.gains[:, 0], batch.gains[:, b])


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_batch_equals_singles_with_weighted_dense_topologies_and_heterogeneous_vehicles(engine):
    # Sums over many weighted links are where a batched BLAS product would round differently.
    rng = np.random.default_rng(5)
    n = 6
    matrix = np.where(rng.random((n, n)) < 0.7, rng.uniform(0.1, 2.0, (n, n)), 0.0)
    matrix[0] = 0.0
    np.fill_diagonal(matrix, 0.0)
    matrix[np.arange(1, n), np.arange(n - 1)] += 0.3  # keep the leader reachable
    data = scenario(runs=5, **{**RANDOM, "platoon.followers": n - 1,
                               "platoon.lag": list(rng.uniform(0.2, 0.9, n)),
                               "platoon.initial": {"position_error": list(rng.normal(size=n - 1))},
                               "topology": {"type": "custom", "matrix": matrix.tolist()},
                               "controller.gains": [0.3, 0.7, 0.1], "simulation.engine": engine})
    batch = run(data)
    model = model_of(data)
    for b in range(5):
        single = simulate(model, [RunKey(data["seed"], b)])
        np.testing.assert_array_equal(single.states[:, 0], batch.states[:, b])


def test_random_walk_delays_batch_equals_singles():
    data = scenario(runs=3, **{"network": {"type": "prescribed",
                                           "delay": {"type": "random-walk", "initial": 0.1, "step": 0.01, "bound": 0.3}},
                               "simulation.duration": 5.0})
    batch = run(data)
    model = model_of(data)
    assert batch.age.max() <= 0.3 and batch.age.min() >= 0.0
    for b in range(3):
        single = simulate(model, [RunKey(data["seed"], b)])
        np.testing.assert_array_equal(single.position[:, 0], batch.position[:, b])


def test_same_scenario_and_seed_give_identical_numbers_and_another_seed_does_not():
    first, second = run(scenario(**RANDOM)), run(scenario(**RANDOM))
    np.testing.assert_array_equal(first.position, second.position)
    np.testing.assert_array_equal(first.age, second.age)
    other = run(scenario(seed=99, **RANDOM))
    assert not np.array_equal(first.age, other.age)


def test_relabelling_the_runs_does_not_change_a_run():
    # Run 2 of a 3-run batch is run 2 of a 5-run batch.
    small, large = run(scenario(runs=3, **RANDOM)), run(scenario(runs=5, **RANDOM))
    np.testing.assert_array_equal(small.position[:, 2], large.position[:, 2])
