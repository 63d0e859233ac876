"""The junction's per-vehicle controller (junction/agent.py) against the crossing
simulation, and the coordinator's join rule (deploy/coordinator.py) by hand.

With ideal information (beacons every step, no latency, no loss: each vehicle holds the
others' states of the same step) and the order known to all at the step the vehicles join,
the vehicles stepped one by one on what they hold (the deployed run's twin replay) follow
the simulation's vectorized crossing: only the virtual leader is computed differently
(x_L(k_0) + v* (k - k_0) dt instead of a running sum), a rounding difference."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.deploy.coordinator import OrderBook, join
from platoonlab.deploy.junction_twin import replay
from platoonlab.junction.agent import Membership, setup_of
from platoonlab.junction.crossing import simulate_crossing
from platoonlab.core.rng import RunKey
from platoonlab.scenario.load import load

IDEAL = ["network.period=0.01", "network.latency={type=\"constant\", value=0.0}", "network.loss={type=\"none\"}",
         "simulation.duration=30.0", "baseline=false"]


@pytest.mark.parametrize("name", ["deploy-junction-5g"])
def test_agents_on_ideal_information_follow_the_simulation(name):
    setup = setup_of(load(name, IDEAL))
    K, n, dt = setup.n_steps, setup.n, setup.dt
    sim = simulate_crossing(setup.junction, setup.vehicles, setup.gains, dt, K * dt, setup.network, [RunKey(1, 0)])
    rank = sim.rank[:, 0]
    k_join = int(np.flatnonzero((rank >= 0).all(axis=1))[0])
    assert (rank[k_join - 1] < 0).all()  # junction-seed-5g: all three join in one step (docs/deploy.md)
    # The order as the coordinator would make it from the states of the join step.
    x = sim.x[k_join, 0]
    book = OrderBook()
    slot = setup.inside + setup.column("length") + setup.gains.margin
    assert join(book, k_join, {j: (k_join, x[j], sim.v[k_join, 0, j]) for j in range(n)}, setup.junction.cz_radius,
                slot, setup.gains.crossing_speed, dt)
    assert [book.ranks[j][0] for j in range(n)] == list(rank[k_join])  # the same crossing order as the simulation
    order = Membership.of(n, 1, book.leader_step, book.leader_x, [(j, r, d) for j, (r, d) in book.ranks.items()])
    gen = np.repeat(np.arange(K + 1)[:, None], setup.links.size, axis=1)
    versions = np.where(np.arange(K + 1)[:, None] >= k_join, 1, -1) * np.ones((1, n), dtype=int)
    states = replay(setup, gen, versions, {1: order})
    moved = np.abs(sim.x[:, 0] - sim.x[0, 0]).max()
    assert moved > 200.0  # they crossed
    assert np.abs(states[..., 0] - sim.x[:, 0]).max() < 1e-8  # measured 4.5e-11 m
    assert np.abs(states[..., 1] - sim.v[:, 0]).max() < 1e-8
    assert np.abs(states[..., 3] - sim.a[:, 0]).max() < 1e-5  # the applied command


def test_the_coordinator_ranks_the_closest_first_and_gives_the_simulations_slots():
    slot = np.array([10.0, 12.0, 14.0])  # what each needs to clear the CA [m]
    book, dt, v_star, radius = OrderBook(), 0.01, 10.0, 150.0
    # Vehicle 2 is outside the CZ; 0 and 1 inside, 1 closer once both are brought to step 100.
    fresh = {0: (100, -140.0, 10.0), 1: (95, -141.0, 12.0), 2: (100, -151.0, 10.0)}
    assert join(book, 100, fresh, radius, slot, v_star, dt)
    # At step 100 vehicle 1 is at -141 + 12 * 5 * 0.01 = -140.4, vehicle 0 at -140.0: 0 is closer, ranks first
    # and starts the virtual leader at its beacon.
    assert book.ranks[0] == (0, 0.0) and book.leader_step == 100 and book.leader_x == -140.0
    # Vehicle 1: max(tail 0 + slot 10, x_L(95) - x_1 = -140.5 + 141 = 0.5) = 10.
    assert book.ranks[1] == (1, pytest.approx(10.0))
    assert 2 not in book.ranks and book.version == 1
    assert not join(book, 101, fresh, radius, slot, v_star, dt)  # nothing new: no new version
    # A latecomer further back than the tail slot keeps its place: at step 400 the leader is at
    # -140 + 10 * 3 = -110, vehicle 2 enters the CZ at -150: max(10 + 12, -110 + 150 = 40) = 40.
    fresh[2] = (400, -150.0, 10.0)
    assert join(book, 402, fresh, radius, slot, v_star, dt)
    assert book.ranks[2] == (2, pytest.approx(40.0))
    assert book.version == 2 and [o["joined"] for o in book.made] == [[0, 1], [2]]


def test_ties_are_broken_by_vehicle_index():
    book = OrderBook()
    fresh = {2: (10, -100.0, 10.0), 0: (10, -100.0, 10.0), 1: (10, -100.0004, 10.0)}  # equal to the millimetre
    join(book, 10, fresh, 150.0, np.full(3, 5.0), 10.0, 0.01)
    assert [book.ranks[j][0] for j in range(3)] == [0, 1, 2]
