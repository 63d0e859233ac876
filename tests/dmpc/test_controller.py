"""The DMPC controller on the engine: the protocol (conformance), payload attacks reaching
the received trajectories, the Monte Carlo axis."""

from dataclasses import replace

import numpy as np
import pytest

from platoonlab.control.conformance import check_controller
from platoonlab.engine import simulate
from platoonlab.core.rng import RunKey, run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

BEACONS = 'network={ type = "beacon", period = 0.1, phase = "aligned" }'


class Capture:
    """Delegates to a controller and keeps the state after every step."""

    def __init__(self, controller):
        self.inner, self.states = controller, []
        for name in ("name", "linear", "needs_radar", "link_records", "vehicle_records"):
            setattr(self, name, getattr(controller, name))

    def init(self, n_runs):
        return self.inner.init(n_runs)

    def vehicle_values(self, state):
        return self.inner.vehicle_values(state)

    def step(self, view, sensors, state):
        u, state = self.inner.step(view, sensors, state)
        self.states.append(state)
        return u, state


def captured(*sets):
    model = build_model(load("dmpc-paper", [BEACONS, "simulation.duration=3.0", *sets]))
    capture = Capture(model.controller)
    simulate(replace(model, controller=capture), run_keys(0, 1))
    return model, capture.states


def sent_by(state, sender: int, gen: int) -> np.ndarray:
    """The trajectory ``sender`` had published before step ``gen`` (what a beacon of gen carries)."""
    instant = (gen - 1) // 1  # every = 1: one control instant per step
    entry = next(e for e in state.log if e.instant == instant)
    return entry.traj[0, sender]


@pytest.mark.parametrize("name", ["dmpc-paper", "dmpc-beacons-falsification"])
def test_the_controller_conforms(name):
    model = build_model(load(name))
    check_controller(model.controller, model.links)


def test_a_falsified_position_moves_the_whole_received_trajectory():
    attack = 'attacks=[{ type = "falsification", targets = [2], start = 1.0, field = "position", offset = 3.0 }]'
    model, states = captured(attack)
    e = model.links.index(3, 2)
    before, during = states[8], states[25]  # steps 8 and 25: gen 8 (< 1 s) and gen 25
    np.testing.assert_array_equal(before.held[0, e], sent_by(before, 2, int(before.held_gen[0, e])))
    shift = during.held[0, e] - sent_by(during, 2, int(during.held_gen[0, e]))
    np.testing.assert_allclose(shift, np.array([[3.0], [0.0], [0.0]]) * np.ones((1, 21)), atol=1e-12)
    # The sender's own plan, and its leader's information, are untouched.
    np.testing.assert_array_equal(during.held[0, model.links.index(2, 1)],
                                  sent_by(during, 1, int(during.held_gen[0, model.links.index(2, 1)])))


def test_a_replayed_beacon_carries_the_replayed_instants_trajectory():
    model, states = captured('attacks=[{ type = "replay", targets = [2], start = 1.0, lag = 0.5 }]')
    e = model.links.index(3, 2)
    state = states[25]
    gen = int(state.held_gen[0, e])
    np.testing.assert_array_equal(state.held[0, e], sent_by(state, 2, gen - 5))  # 0.5 s = 5 steps earlier
    assert not np.array_equal(state.held[0, e], sent_by(state, 2, gen))


def test_a_batch_of_runs_equals_the_runs_one_by_one():
    loaded = load("dmpc-beacons-falsification", ["runs=3", "simulation.duration=12.0"])
    model = build_model(loaded)
    batch = simulate(model, run_keys(loaded.scenario.seed, 3))
    assert not np.array_equal(batch.age[:, 0], batch.age[:, 1])  # the replicas' channels differ
    for b in range(3):
        single = simulate(build_model(loaded), [RunKey(loaded.scenario.seed, b)])
        np.testing.assert_array_equal(single.states[:, 0], batch.states[:, b])
        for name, values in batch.vehicle_records.items():
            np.testing.assert_array_equal(single.vehicle_records[name][:, 0], values[:, b], err_msg=name)
