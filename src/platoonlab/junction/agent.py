"""One junction vehicle's controller as it runs on the vehicle: what it knows (its own state,
the freshest beacon of every other vehicle, the latest virtual-platoon order it received)
in, its acceleration command out. A deployed vehicle's process (deploy/junction_vehicle.py)
and the deployed run's twin (deploy/junction_twin.py) step it; the law and the vehicle
model are junction/law.py's, the ones the crossing simulation runs.

What differs from the simulation (junction/crossing.py), where membership is central and
instantaneous: here the ranks, slots D and the virtual leader's start come in an *order*
(from the coordinator, deploy/coordinator.py), and whether another vehicle j is still a
member (has not cleared the CA) is read from j's freshest beacon, not from its true
position now. With no order yet, or once it has cleared the CA, the vehicle cruises.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .law import advance, cruise_command, exponents, member_of, virtual_platoon_command


@dataclass(frozen=True)
class JunctionSetup:
    """What every process of a deployed junction derives from the scenario (run 0)."""

    junction: object  # geometry.Junction
    vehicles: list  # crossing.CrossingVehicle
    gains: object  # crossing.FiniteTimeGains
    network: object  # network.beacons.BeaconConfig
    links: object  # network.topology.Links: every ordered pair (cellular: everyone hears everyone)
    dt: float  # [s]
    n_steps: int  # K

    @property
    def n(self) -> int:
        return len(self.vehicles)

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(v, name) for v in self.vehicles], dtype=float)

    @property
    def s_in(self) -> np.ndarray:
        return np.array([v.route.s_in for v in self.vehicles])

    @property
    def inside(self) -> np.ndarray:
        return np.array([v.route.inside for v in self.vehicles])

    def initial(self) -> np.ndarray:
        """(n, 4) [x, v, a, u] at step 0, x relative to each vehicle's CA entry (as crossing.py)."""
        state = np.zeros((self.n, 4))
        state[:, 0] = self.column("s0") - self.s_in
        state[:, 1] = [v.v_des if v.v0 is None else v.v0 for v in self.vehicles]
        return state


def setup_of(loaded) -> JunctionSetup:
    """The JunctionSetup of a loaded junction scenario (InputError located in the file)."""
    from ..network.topology import Links
    from .build import gains_of, run0_of

    sc = loaded.scenario
    junction, vehicles, network = run0_of(loaded)
    n = len(vehicles)
    return JunctionSetup(junction, vehicles, gains_of(sc), network, Links.from_adjacency(np.ones((n, n)) - np.eye(n)),
                         sc.simulation.dt, int(round(sc.simulation.duration / sc.simulation.dt)))


@dataclass(frozen=True)
class Membership:
    """A virtual-platoon order as a vehicle holds it: rank (n,) (-1: not a member), slot
    D (n,) [m] behind the virtual leader, and the leader x_L(k_0) = leader_x at leader_step."""

    version: int
    rank: np.ndarray
    offset: np.ndarray
    leader_step: int
    leader_x: float

    @classmethod
    def of(cls, n: int, version: int, leader_step: int, leader_x: float, members) -> "Membership":
        rank, offset = np.full(n, -1), np.zeros(n)
        for vehicle, r, d in members:
            rank[vehicle], offset[vehicle] = r, d
        return cls(version, rank, offset, leader_step, leader_x)

    def leader_at(self, k: int, speed: float, dt: float) -> float:
        """x_L(k) = x_L(k_0) + v* (k - k_0) dt [m]."""
        return self.leader_x + speed * (k - self.leader_step) * dt


class VirtualPlatoonAgent:
    """Vehicle i's finite-time controller on the information it holds (module docstring)."""

    def __init__(self, setup: JunctionSetup, i: int):
        self.i, self.setup = i, setup
        self.gains, self.exps = setup.gains, exponents(setup.gains)
        self.in_links = np.flatnonzero(setup.links.receiver == i)
        self.senders = setup.links.sender[self.in_links]
        self.receivers = np.zeros(self.in_links.size, dtype=int)  # rows of a (1, .) view: this vehicle's
        self.length, self.inside = setup.column("length"), setup.inside
        self.a_min, self.a_max = setup.vehicles[i].a_min, setup.vehicles[i].a_max
        self.v_des = np.array([[setup.vehicles[i].v_des]])

    def command(self, k: int, own: np.ndarray, known: np.ndarray, order: Membership | None) -> float:
        """The saturated acceleration command at step k [m/s^2]: own (>= 2,) its [x, v] now,
        known (n, >= 2) the freshest beacon's [x, v] of every vehicle (its own row unused)."""
        i, g = self.i, self.gains
        x, v = known[:, 0].copy(), known[:, 1].copy()
        x[i], v[i] = own[0], own[1]
        u = cruise_command(g, self.v_des, v[None, i:i + 1])[0, 0]
        if order is not None:
            member = member_of(order.rank, x, self.length, self.inside)
            if member[i]:
                j = self.senders
                slot_gap = (order.offset[j] - order.offset[i])[None]
                target = np.array([[order.leader_at(k, g.crossing_speed, self.setup.dt) - order.offset[i]]])
                u = virtual_platoon_command(g, self.exps, x[None, i:i + 1], v[None, i:i + 1], x[None, j], v[None, j],
                                            slot_gap, member[j][None], self.receivers, target)[0, 0]
        return float(np.clip(u, self.a_min, self.a_max))


class RoutePlant:
    """Vehicle i on its route, as crossing.py moves it: [x, v, a, u] with a = (v' - v)/dt."""

    def __init__(self, setup: JunctionSetup, i: int):
        self.dt, self.v_max = setup.dt, setup.vehicles[i].v_max
        self.state = setup.initial()[i].copy()

    def advance(self, u: float) -> None:
        x, v = self.state[0], self.state[1]
        x_new, v_new = advance(np.array(x), np.array(v), np.array(u), self.dt, self.v_max)
        self.state[:] = (float(x_new), float(v_new), (float(v_new) - v) / self.dt, u)
