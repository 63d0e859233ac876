"""The compiled manoeuvre tick (manoeuvres/tick.py): runs are independent, so how they are
spread over threads cannot change a number; a run's outcome does not depend on its batch."""

import dataclasses

import numpy as np

from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate

ARRAYS = ("states", "y", "phase", "pred", "lead", "min_gap", "collisions", "done", "aborted", "sent", "rejected",
          "first_rejected")


def _short(setup, duration):
    steps = int(round(duration / setup.dt))
    return dataclasses.replace(setup, duration=duration, leader_speed=setup.leader_speed[:steps + 1],
                               leader_accel=setup.leader_accel[:steps + 1])


def test_the_thread_count_and_the_batch_change_no_number():
    setup = _short(builtin("join-back-lossy"), 36.0)
    keys = run_keys(5, 6)
    one, two = simulate(setup, keys, threads=1), simulate(setup, keys, threads=2)
    alone = simulate(setup, keys[4:5], threads=1)  # run 4 by itself
    assert np.all(one.done[:, 0] > 0)  # the joins happen: the runs differ from step to step
    for name in ARRAYS:
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
        batch = getattr(one, name)
        assert np.array_equal(batch[:, 4:5] if batch.ndim > 2 and name not in ("done", "aborted", "sent")
                              else batch[4:5], getattr(alone, name)), name
