"""The runs of a junction scenario simulated together, each with its own vehicles, give
every run what it gets simulated alone: the same bytes in every record and metric."""

import json

import numpy as np
import pytest

from platoonlab.junction.run import execute_junction
from platoonlab.scenario.load import load

FIELDS = ("s", "v", "a", "rank", "epsilon", "flagged", "engaged", "ca_times")
CASES = {  # the guard; payload attacks with Algorithm 1; a radio channel between the arms
    "junction-stale-guard": ["runs=3", "simulation.duration=40"],
    "junction-falsification-v1": ["runs=3", "simulation.duration=40"],
    "junction-seed-lte-mode4": ["runs=3", "simulation.duration=20"],
}


def assert_same_crossing(alone, together):
    assert (alone is None) == (together is None)
    if alone is None:
        return
    assert alone.vehicles == together.vehicles
    for name in FIELDS:
        a, b = getattr(alone, name), getattr(together, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes(), name
            assert b.flags.c_contiguous, name  # laid out as a batch of one run's


@pytest.mark.parametrize("name", sorted(CASES))
def test_runs_together_give_each_run_its_crossing_alone(name):
    loaded = load(name, ["animation=false"] + CASES[name])
    alone, together = execute_junction(loaded, batch=1), execute_junction(loaded)
    assert len(together.results) == loaded.scenario.runs
    assert len({repr(res.vehicles) for res in together.results}) > 1 or loaded.scenario.vehicles
    for pair in zip(alone.results + alone.baselines, together.results + together.baselines):
        assert_same_crossing(*pair)
    assert json.dumps(alone.metrics, default=repr) == json.dumps(together.metrics, default=repr)


def test_batches_of_two_report_progress_as_they_complete():
    loaded = load("junction-random", ["runs=5", "simulation.duration=20", "animation=false"])
    seen = []
    two_by_two = execute_junction(loaded, lambda done, total: seen.append((done, total)), batch=2)
    assert seen == [(2, 5), (4, 5), (5, 5)]
    whole = execute_junction(loaded)
    assert json.dumps(two_by_two.metrics, default=repr) == json.dumps(whole.metrics, default=repr)
    for res_a, res_b in zip(two_by_two.results, whole.results):
        assert np.array_equal(res_a.s, res_b.s)
