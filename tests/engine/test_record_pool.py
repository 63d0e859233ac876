"""The compiled engine's record buffers, reused from run to run (engine/compiled/records.py)."""

import gc

import numpy as np
import pytest

from platoonlab.engine import compiled
from platoonlab.engine.compiled import records
from platoonlab.core.rng import RunKey
from tests.helpers import model_of, scenario

NOISY = {"network.latency": {"type": "uniform", "low": 0.0, "high": 0.2}, "simulation.duration": 5.0}


@pytest.fixture(autouse=True)
def empty_pool(monkeypatch):
    monkeypatch.delenv("PLATOONLAB_RECORD_POOL_MB", raising=False)
    records.clear()
    yield
    records.clear()


def address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def test_a_buffer_is_handed_out_again_only_once_every_view_of_it_is_gone():
    first = records.empty((10, 3))
    where = address(first)
    view = first.transpose()[1:]  # what a SimResult keeps: views
    del first
    assert address(records.empty((10, 3))) != where  # `view` still holds the buffer
    del view
    gc.collect()
    again = records.empty((10, 3))
    assert address(again) == where and again.shape == (10, 3) and again.flags.c_contiguous
    assert address(records.empty((5, 6))) != where  # the same size, but in use
    assert address(records.empty((4,), np.int32)) != where  # another size: a buffer of its own


def test_unused_buffers_beyond_the_cap_are_dropped_oldest_first(monkeypatch):
    monkeypatch.setenv("PLATOONLAB_RECORD_POOL_MB", str(3 * 8000 / 2**20))  # three buffers of 8000 bytes
    for _ in range(5):
        records.empty((1000,))  # each dropped at once: one buffer serves all
    assert records.kept_bytes() == 8000
    held = [records.empty((1000,)) for _ in range(5)]  # in use: kept whatever the cap
    assert records.kept_bytes() == 5 * 8000
    del held
    records.empty((10,))  # a new request trims the unused ones to the cap
    assert records.kept_bytes() <= 3 * 8000 + 80


def test_a_cap_of_zero_turns_the_pool_off(monkeypatch):
    monkeypatch.setenv("PLATOONLAB_RECORD_POOL_MB", "0")
    a = records.empty((100,))
    assert a.base is None and records.kept_bytes() == 0


def test_a_result_kept_by_the_caller_is_not_overwritten_by_the_next_runs():
    model = model_of(scenario(**NOISY))
    kept = compiled.simulate(model, [RunKey(1, 0)])
    copies = kept.states.copy(), kept.age.copy(), kept.gains.copy()
    for index in range(1, 4):  # the same shapes, other numbers
        other = compiled.simulate(model, [RunKey(1, index)])
        assert not np.array_equal(other.age, copies[1])
        del other
    np.testing.assert_array_equal(kept.states, copies[0])
    np.testing.assert_array_equal(kept.age, copies[1])
    np.testing.assert_array_equal(kept.gains, copies[2])


def test_a_loop_of_runs_whose_results_are_dropped_reuses_the_same_buffers():
    model = model_of(scenario(**NOISY))
    compiled.simulate(model, [RunKey(1, 0)])
    after_one = records.kept_bytes()
    for index in range(1, 4):
        compiled.simulate(model, [RunKey(1, index)])
    assert after_one > 0 and records.kept_bytes() == after_one
