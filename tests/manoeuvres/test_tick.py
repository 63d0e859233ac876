"""The compiled manoeuvre tick (manoeuvres/tick.py): runs are independent, so how they are
spread over threads cannot change a number; a run's outcome does not depend on its batch;
stepping it one step per call for a plant outside it (SUMO's path) changes nothing when the
plant moves the vehicles as the tick does."""

import numpy as np

from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate
from platoonlab.manoeuvres.lanes import NO_CHANGE
from platoonlab.vehicles.dynamics import ZeroOrderHold
from tests.manoeuvres.runs import shortened

ARRAYS = ("states", "y", "phase", "pred", "lead", "min_gap", "collisions", "done", "aborted", "sent", "rejected",
          "first_rejected", "alarms", "false_alarms", "first_detected", "discarded", "accused")


def test_the_thread_count_and_the_batch_change_no_number():
    setup = shortened(builtin("join-back-lossy"), 36.0)
    keys = run_keys(5, 6)
    one, two = simulate(setup, keys, threads=1), simulate(setup, keys, threads=2)
    alone = simulate(setup, keys[4:5], threads=1)  # run 4 by itself
    assert np.all(one.done[:, 0] > 0)  # the joins happen: the runs differ from step to step
    for name in ARRAYS:
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
        batch = getattr(one, name)
        assert np.array_equal(batch[:, 4:5] if batch.ndim > 2 and name not in ("done", "aborted", "sent")
                              else batch[4:5], getattr(alone, name)), name


class _SameMotion:
    """A plant outside the tick (loop.Mover) that moves the vehicles as the tick would: the
    exact lag model, the vehicles kept at their lanes' centres (a run with no lane change)."""

    def __init__(self, setup):
        self.integrator = ZeroOrderHold(setup.lag, setup.dt, setup.u_min, setup.u_max)
        self.y = setup.lane * setup.road.lane_width
        self.state = np.zeros((1, setup.n, 4))
        self.state[0, :, 0], self.state[0, :, 1] = setup.position, setup.speed
        self.asked = 0

    def steer(self, change, target):
        self.asked += int((change != NO_CHANGE).sum())

    def step(self, u):
        command = self.integrator.command(self.state, u[None].copy())
        self.state[..., :3] = self.integrator.advance(self.state, u[None], command, None)
        return self.state[0, :, :3].copy()


def test_a_plant_stepped_one_step_per_call_changes_no_number():
    # split-lossy: beacons lost (the block's channel decisions indexed from its start, not
    # from the step a call begins), the split-off leader's ramp, nobody changes lane.
    setup = shortened(builtin("split-lossy"), 30.0)
    keys = run_keys(3, 1)
    native, plant = simulate(setup, keys), _SameMotion(setup)
    stepped = simulate(setup, keys, plant=plant)
    assert native.done[0, 0] > 0 and plant.asked == 0
    for name in ARRAYS:
        assert np.array_equal(getattr(native, name), getattr(stepped, name)), name
