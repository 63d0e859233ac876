"""The virtual platoon and its finite-time controller, and the crossing simulation.

Each vehicle i drives its route; x_i = s_i - s_in,i is its position relative to its CA
entry (x_i = -p_i, the seed's distance to the CA with the sign flipped so that x grows as
it advances). Vehicles r' = v, v' = u / M_i with acceleration and speed limits.

Virtual platoon (seed, "... as Virtual Platoon"): when a vehicle's p_i falls below the CZ
radius it joins the platoon at its tail: rank = number of vehicles that joined before it
(vehicles entering in the same step are ranked by p, closest first = crosses first); a
latecomer already further back than the tail slot gets a slot where it is.
Rank r's slot trails the virtual leader by D_r = sum_{q < r} (inside length_q + length_q +
margin) (rank q must clear the CA before rank q+1 enters, at the common speed). The virtual
leader starts on the first member, x_0(t) = x_0(t_0) + v* (t - t_0); its
position and the crossing speed v* are known to every member without delay. Every vehicle
keeps its own slot, also when its route does not conflict with its neighbours' (a
conservative choice: sharing slots between non-conflicting routes is not done).

Finite-time controller (seed, "Cooperative driving control strategy at traffic junction"),
on the members' delayed beacons (x_j, v_j at t - tau_ij) and the virtual leader (index L):

    u_i / M_i = - k_p sum_j a_ij sig(x_i - x_j - x*_ij)^a_x - k_v sum_j a_ij sig(v_i - v_j)^a_v,
    sig(z)^a = sign(z) |z|^a

The seed prints a_x = 2 alpha/(1 + alpha), a_v = alpha. That law is not homogeneous and
converges only polynomially; the finite-time law of the literature (Bhat & Bernstein,
SIAM J. Control Optim. 2005; Wang & Xiao, IEEE TAC 2010) has a_x = alpha,
a_v = 2 alpha/(1 + alpha). Both are available (``exponents``); "homogeneous" is the default.

with x*_ij = D_j - D_i, a_ij = 1 between members and to the virtual leader. (The seed
writes the law as a force; k_p, k_v [1/s^2, 1/s] scale it as an acceleration.) Outside
the CZ, and after leaving the CA, a vehicle tracks its own desired speed:
u / M = k_c (v_des - v). The uncoordinated baseline does that everywhere.

With ``detection`` (Algorithm 1, junction/detection.py) the consensus acts on the
delay-compensated gamma_ij = x_i - x_j(t - tau_ij) - x*_ij - tau_ij v* (the seed's resilient
law) and, with mitigation, only over the members whose link has engaged and who are not
flagged; the virtual leader term is unchanged. Without it the loop is untouched.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from operator import attrgetter

import numpy as np

from ..attacks import split_attacks
from ..attacks.channel import ChannelAttacks
from ..attacks.payload import PayloadAttacks
from ..core.history import StateHistory
from ..core.rng import RunKey
from ..engine.beacon_network import BeaconNetwork
from ..network.beacons import BeaconConfig
from ..network.topology import Links
from .detection import CrossingDetection, VirtualPlatoonDetection
from .geometry import Junction, Route, conflict_table
from .guard import GuardLinks, StaleGuard, guard_commands, safe_age
from .law import advance, cruise_command, exponents, member_of, sig, virtual_platoon_command  # noqa: F401 (sig: re-exported)


@dataclass(frozen=True)
class CrossingVehicle:
    route: Route
    mass: float  # [kg]
    length: float  # [m]
    a_min: float  # [m/s^2] (negative)
    a_max: float  # [m/s^2]
    v_max: float  # [m/s]
    v_des: float  # [m/s] own cruise speed
    s0: float = 0.0  # [m] arc length at t = 0
    v0: float | None = None  # [m/s] speed at t = 0 (default v_des)
    model: str = "custom"  # its name in junction.schema.MODELS (xc90, s90, fh16), for reports


@dataclass(frozen=True)
class FiniteTimeGains:
    alpha: float = 0.6  # in (0, 1)
    #: "homogeneous": sig(position)^alpha and sig(speed)^(2 alpha/(1 + alpha)), the
    #: finite-time law of Bhat & Bernstein (2005) / Wang & Xiao; "seed": the exponents as
    #: the seed prints them (position 2 alpha/(1 + alpha), speed alpha), which is not
    #: homogeneous and converges only polynomially (tests/junction).
    exponents: str = "homogeneous"
    k_p: float = 1.0  # [1/s^2]
    k_v: float = 1.5  # [1/s]
    k_c: float = 0.5  # [1/s] cruise
    crossing_speed: float = 10.0  # v* [m/s]
    margin: float = 4.0  # [m] between one vehicle leaving the CA and the next entering


@dataclass
class CrossingResult:
    time: np.ndarray  # (R,)
    s: np.ndarray  # (R, B, N) arc length [m]
    v: np.ndarray  # (R, B, N) [m/s]
    a: np.ndarray  # (R, B, N) [m/s^2]
    rank: np.ndarray  # (R, B, N) virtual-platoon rank (-1: not a member yet)
    vehicles: list[CrossingVehicle]
    junction: Junction
    coordinated: bool
    links: Links | None = None  # the beacon links i <- j (every ordered pair)
    attacks: list = field(default_factory=list)  # the attacks run (payload and channel)
    detection: CrossingDetection | None = None  # Algorithm 1's settings, if it ran
    epsilon: np.ndarray | None = None  # (R, B, E) eps_ij [m] (nan: not both members)
    flagged: np.ndarray | None = None  # (R, B, E) j in M_i
    engaged: np.ndarray | None = None  # (R, B, E) link i <- j has engaged (junction/detection.py)
    ca_times: np.ndarray | None = None  # (B, N, 2) CA entry and exit [s], exact between steps (nan: never)
    radio: object = None  # a radio channel's counts (network/radio/stats.RadioStats), None without one

    @property
    def x(self) -> np.ndarray:
        """Position relative to each vehicle's CA entry (R, B, N) [m]."""
        return self.s - np.array([veh.route.s_in for veh in self.vehicles])

    @property
    def p(self) -> np.ndarray:
        """The seed's signed distance to the CA (R, B, N) [m]."""
        return -self.x


def simulate_crossing(junction: Junction, vehicles: list[CrossingVehicle], gains: FiniteTimeGains, dt: float,
                      duration: float, beacons: BeaconConfig, keys: list[RunKey], coordinated: bool = True,
                      record_every: int = 1, attacks: list | None = None,
                      detection: CrossingDetection | None = None, guard: StaleGuard | None = None) -> CrossingResult:
    """Simulate the crossing of ``vehicles`` (the same in every run) for the replicas ``keys``;
    ``attacks``: payload and channel attacks of :mod:`platoonlab.attacks` on the beacons
    (positions are x, speeds v); ``detection``: the members run Algorithm 1 on each other's
    beacons (junction/detection.py) and, with mitigation, drop flagged members from the
    consensus (the virtual leader stays); ``guard``: members stop before the CA on stale
    information (junction/guard.py)."""
    batch = _simulate(junction, [vehicles] * len(keys), gains, dt, duration, beacons, keys, coordinated, record_every,
                      attacks, detection, guard)
    return batch.result(vehicles, batch.network.radio_stats())


def simulate_crossings(junction: Junction, fleets: list[list[CrossingVehicle]], gains: FiniteTimeGains, dt: float,
                       duration: float, beacons: BeaconConfig, keys: list[RunKey], coordinated: bool = True,
                       record_every: int = 1, attacks: list | None = None, detection: CrossingDetection | None = None,
                       guard: StaleGuard | None = None) -> tuple[list[CrossingResult], object]:
    """The runs ``keys`` together, run b with its own vehicles ``fleets[b]`` (the same number in
    every run): one CrossingResult per run, each as :func:`simulate_crossing` gives it for that
    run alone, and the channel's counts over the batch (RadioStats, None without a radio; its
    latency histogram is the batch's, the runs' own counts have none)."""
    batch = _simulate(junction, fleets, gains, dt, duration, beacons, keys, coordinated, record_every, attacks,
                      detection, guard)
    run_radio = batch.network.run_radio_stats() or [None] * len(fleets)
    results = [batch.result(fleet, run_radio[b], b) for b, fleet in enumerate(fleets)]
    return results, batch.network.radio_stats()


def _column(fleets: list[list[CrossingVehicle]], read) -> np.ndarray:
    """(B, N) of ``read(vehicle)`` over every run's vehicles."""
    return np.array([[read(veh) for veh in fleet] for fleet in fleets], dtype=float)


@dataclass
class _Batch:
    """What the loop leaves: the records (R, B, .) over every run, for CrossingResult."""

    time: np.ndarray
    out: dict
    ca_times: np.ndarray
    junction: Junction
    coordinated: bool
    links: Links
    attacks: list
    detection: CrossingDetection | None
    network: BeaconNetwork

    def result(self, vehicles: list[CrossingVehicle], radio, run: int | None = None) -> CrossingResult:
        """The CrossingResult of every run (run None: the batch's records) or of run ``run``
        alone (copies of its records, contiguous as a batch of that run alone lays them out)."""
        def of_run(a):
            return a if a is None or run is None else np.ascontiguousarray(a[:, run:run + 1])

        out = self.out
        ca = self.ca_times if run is None else self.ca_times[run:run + 1].copy()
        return CrossingResult(self.time, of_run(out["s"]), of_run(out["v"]), of_run(out["a"]), of_run(out["rank"]),
                              vehicles, self.junction, self.coordinated, self.links, list(self.attacks),
                              self.detection, of_run(out.get("epsilon")), of_run(out.get("flagged")),
                              of_run(out.get("engaged")), ca, radio)


def _simulate(junction: Junction, fleets: list[list[CrossingVehicle]], gains: FiniteTimeGains, dt: float,
              duration: float, beacons: BeaconConfig, keys: list[RunKey], coordinated: bool, record_every: int,
              attacks: list | None, detection: CrossingDetection | None, guard: StaleGuard | None) -> _Batch:
    """The crossing loop over the runs ``keys``, run b with the vehicles ``fleets[b]``."""
    n, n_runs = len(fleets[0]), len(keys)
    K = int(round(duration / dt))
    # Per run and vehicle (B, N): each run drives its own vehicles.
    s_in, inside, length, a_min, a_max, v_max, v_des = (
        _column(fleets, attrgetter(name))
        for name in ("route.s_in", "route.inside", "length", "a_min", "a_max", "v_max", "v_des"))
    slot = inside + length + gains.margin  # how far rank r+1 trails rank r

    state = np.zeros((n_runs, n, 4))  # [x, v, a, u] with x relative to the CA entry
    state[..., 0] = _column(fleets, attrgetter("s0")) - s_in
    state[..., 1] = _column(fleets, lambda veh: veh.v_des if veh.v0 is None else veh.v0)
    alpha = np.ones((n, n)) - np.eye(n)
    links = Links.from_adjacency(alpha)  # every vehicle hears every other (cellular)
    if guard is not None:
        conflicts = np.stack([conflict_table([veh.route for veh in fleet]) for fleet in fleets])  # (B, N, N)
        guard_links = GuardLinks.of(links.receiver, links.sender, conflicts, safe_age(gains.margin, a_min, a_max),
                                    a_min, length, inside)
    payload, channel, _ = split_attacks(attacks or [])
    network = BeaconNetwork(beacons, links, keys, dt, state, K,
                            PayloadAttacks(payload, links.sender, keys, dt) if payload else None,
                            ChannelAttacks(channel, links.receiver, keys, dt, K) if channel else None,
                            coordinates=route_points([[veh.route for veh in fleet] for fleet in fleets], s_in))
    history = StateHistory(network.history_depth, state)
    state = history.slot(0)

    rank = np.full((n_runs, n), -1)
    offset = np.zeros((n_runs, n))  # D of each member's slot behind the virtual leader
    leader_x = np.full(n_runs, np.nan)  # virtual leader, per run
    next_rank = np.zeros(n_runs, dtype=int)
    tail = np.zeros(n_runs)  # D of the last slot given
    last_slot = np.zeros(n_runs)  # what the last member needs to clear the CA [m]
    exps = exponents(gains)
    rec = list(range(0, K + 1, record_every))
    out = {k: np.empty((len(rec), n_runs, n)) for k in ("s", "v", "a", "rank")}
    detector = VirtualPlatoonDetection(links, detection) if coordinated and detection is not None else None
    if detector is not None:
        checks = detector.init(n_runs)
        discard = detection.params.mitigation
        out["epsilon"] = np.empty((len(rec), n_runs, links.size))
        out["flagged"] = np.empty((len(rec), n_runs, links.size), bool)
        out["engaged"] = np.empty((len(rec), n_runs, links.size), bool)
    ca_times = np.full((n_runs, n, 2), np.nan)
    thresholds = np.stack([np.zeros((n_runs, n)), inside + length])  # x at the CA entry, and at its exit
    ca_times[..., 0] = np.where(state[..., 0] >= thresholds[0], 0.0, np.nan)
    ca_times[..., 1] = np.where(state[..., 0] > thresholds[1], 0.0, np.nan)
    row = 0
    for k in range(K + 1):
        x, v = state[..., 0], state[..., 1]
        view = network.step(k, history)
        if coordinated:
            joining = (rank < 0) & (-x <= junction.cz_radius)
            for b in np.flatnonzero(joining.any(axis=1)):
                new = np.flatnonzero(joining[b])
                for i in new[np.argsort(-x[b, new])]:  # closest to the CA first
                    if next_rank[b] == 0:
                        leader_x[b] = x[b, i]  # the virtual leader starts on the first member
                        offset[b, i] = 0.0
                    else:  # behind the previous tail by what that one needs to clear the CA, or,
                        # for a latecomer already further back, where it is (no catching up)
                        offset[b, i] = max(tail[b] + last_slot[b], leader_x[b] - x[b, i])
                    tail[b], last_slot[b] = offset[b, i], slot[b, i]
                    rank[b, i] = next_rank[b]
                    next_rank[b] += 1
        member = member_of(rank, x, length, inside)  # in the platoon until it has cleared the CA
        if detector is not None:
            checks = detector.step(k * dt, x, view.sender[0], view.age, member, offset, leader_x,
                                   gains.crossing_speed, checks)
        u = cruise_command(gains, v_des, v)
        if coordinated and member.any():
            xj, vj = view.sender[0], view.sender[1]  # (B, E) delayed beacons
            rec_i, snd_j = links.receiver, links.sender
            both = member[:, rec_i] & member[:, snd_j]
            if detector is not None and discard:
                # Mitigation: i counts j's beacons once the link has engaged and until j is flagged.
                both = both & checks.engaged & ~checks.flagged
            # With the detector, the seed's resilient law acts on gamma_ij = d_ij - tau_ij v0, the
            # quantity Algorithm 1 checks; uncompensated, the formation trails the virtual leader.
            compensation = view.age * gains.crossing_speed if detector is not None else None
            target = leader_x[:, None] - offset  # the virtual leader: no delay
            u = np.where(member, virtual_platoon_command(gains, exps, x, v, xj, vj, offset[:, snd_j] - offset[:, rec_i],
                                                         both, rec_i, target, compensation), u)
            if guard is not None:
                u = guard_commands(guard, u, x, v, member, rank, xj, vj, view.age, rec_i, snd_j, guard_links, a_min)
        u = np.clip(u, a_min, a_max)
        if k % record_every == 0:
            out["s"][row], out["v"][row], out["a"][row], out["rank"][row] = x + s_in, v, u, rank
            if detector is not None:
                out["epsilon"][row], out["flagged"][row], out["engaged"][row] = (checks.epsilon, checks.flagged,
                                                                                 checks.engaged)
            row += 1
        if k < K:
            nxt = history.slot(k + 1)
            x_new, v_new = advance(x, v, u, dt, v_max)
            ca_crossings(ca_times, k * dt, dt, x, v, x_new, v_new, thresholds)  # before nxt may overwrite x
            nxt[..., 2] = (v_new - v) / dt
            nxt[..., 0] = x_new
            nxt[..., 1] = v_new
            nxt[..., 3] = u
            state = nxt
            leader_x = leader_x + gains.crossing_speed * dt
    out["rank"] = out["rank"].astype(int)
    return _Batch(np.array(rec) * dt, out, ca_times, junction, coordinated, links, list(attacks or []),
                  detection if detector is not None else None, network)


def route_points(routes: list[list[Route]], s_in: np.ndarray):
    """x (B, N) relative to each vehicle's CA entry -> its point on its route (B, N, 2) [m]: where a
    radio channel takes the distance between two vehicles on different arms. ``routes[b][i]``: run
    b's vehicle i; the vehicles on one route (of the junction's twelve) are placed together."""
    flat = [route for fleet in routes for route in fleet]
    on_route = {route: np.flatnonzero([r == route for r in flat]) for route in dict.fromkeys(flat)}

    def points(x: np.ndarray) -> np.ndarray:
        s = (x + s_in).ravel()
        out = np.empty((s.size, 2))
        for route, where in on_route.items():
            out[where] = route.point(s[where])
        return out.reshape(*x.shape, 2)
    return points


def ca_crossings(ca_times, t, dt, x, v, x_new, v_new, thresholds) -> None:
    """Fill the CA entry (column 0) and exit (column 1) times first reached in the step
    [t, t + dt] from x to x_new (module docstring: the root of the within-step quadratic);
    thresholds (2, N), or (2, B, N) where each run has its own vehicles."""
    for col, strict in ((0, False), (1, True)):
        X = thresholds[col]
        crossed = (x_new > X) if strict else (x_new >= X)
        hit = np.isnan(ca_times[..., col]) & crossed
        if not hit.any():
            continue
        b, i = np.nonzero(hit)
        d = np.broadcast_to(X, x.shape)[b, i] - x[b, i]  # > 0 (not yet crossed at t), <= the step's advance
        v0 = v[b, i]
        c = (v_new[b, i] - v0) / dt
        root = np.sqrt(np.maximum(v0 * v0 + 2.0 * c * d, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(v0 + root > 0.0, 2.0 * d / (v0 + root), dt)
        ca_times[b, i, col] = t + np.clip(s, 0.0, dt)
