"""The conformance check over every controller, and the check's own ability to fail."""

import numpy as np
import pytest

from platoonlab.control.adaptive_sync import AdaptiveSync
from platoonlab.control.conformance import check_controller
from platoonlab.control.predictive_detection import PredictiveParams, PredictiveResilientConsensus
from platoonlab.control.resilient import ResilientConsensus
from platoonlab.control.spacing import SpacingPolicy
from platoonlab.network.topology import Links, adjacency


def controllers(kind: str):
    links = Links.from_adjacency(adjacency(kind, 5))
    d_const, d_speed = SpacingPolicy(5.0, 0.5).link_terms(links, np.full(5, 4.0))
    gains = np.tile([[1.0], [2.0], [0.5]], (1, links.size))
    yield links, AdaptiveSync(links, d_const, d_speed, gains, np.full((3, links.size), 0.1), 0.01, adaptive=True)
    yield links, AdaptiveSync(links, d_const, d_speed, gains, np.zeros((3, links.size)), 0.01, adaptive=False)
    if (links.sender == 0).sum() == 4:  # the resilient law reads v0 from the leader's beacons
        b, k = np.full(5, 3.0), np.full(links.size, 2.0)
        yield links, ResilientConsensus(links, d_const, d_speed, b, k, 0.01, delta=0.5, sequential=True)
        # Tight bounds: random views flag, so the state moves through every branch.
        params = PredictiveParams(0.8, 3.5, 0.01, 0.01, 0.01, 0.5, 0.02, mitigation=True)
        yield links, PredictiveResilientConsensus(links, d_const, d_speed, b, k, 0.01, np.full(5, 0.5), params)


@pytest.mark.parametrize("kind", ["lpf", "pf", "blf", "br"])
def test_every_controller_conforms(kind):
    for links, controller in controllers(kind):
        check_controller(controller, links)


def test_adaptive_controller_is_not_declared_linear_and_would_fail_if_it_were():
    links, adaptive = next(controllers("lpf"))
    assert not adaptive.linear
    adaptive.linear = True  # a false claim: its gains grow with the squared errors
    adaptive.zeta_dt = adaptive.zeta_dt * 1e6
    check_controller(adaptive, links)  # one step from the initial gains is still linear ...
    state = adaptive.init(3)
    rng = np.random.default_rng(1)
    from platoonlab.control.conformance import random_view

    from platoonlab.control.conformance import random_sensors

    _, state = adaptive.step(random_view(links, 3, rng), random_sensors(5, 3, rng), state)
    assert not np.allclose(state.gains, adaptive.init(3).gains)  # ... but the gains moved


class Mutator:
    name = "mutator"
    linear = False

    def init(self, n_runs):
        return None

    def step(self, view, sensors, state):
        view.sender[...] = 0.0
        return np.zeros((view.age.shape[0], 5)), state


def test_the_check_catches_a_controller_that_mutates_its_input():
    links = Links.from_adjacency(adjacency("lpf", 5))
    with pytest.raises(AssertionError, match="mutated the link view"):
        check_controller(Mutator(), links)
