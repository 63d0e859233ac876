"""The manoeuvre loop: the closed-loop tick of engine/numpy_loop.py on a road with lanes,
with membership that changes during the run (docs/manoeuvres.md), vectorized over runs.

Per step k: messages of step k into the ring -> beacons (BeaconNetwork over the full
graph) -> messages delivered, formation versions adopted -> supervisor -> lane changes ->
laws selected per vehicle -> leader command, saturation -> collisions -> record ->
integrator. The fixed-platoon engines are untouched by this module.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core.history import CTL, POS, SPD, StateHistory
from ..attacks.schedule import Schedule
from ..core.rng import RunKey
from ..network.beacons import BeaconConfig, BeaconNetwork
from ..network.channel import LinkChannelParams
from ..network.topology import Links
from ..vehicles.dynamics import ZeroOrderHold
from . import laws
from . import messages as msg
from .lanes import bumper_gaps, lane_of, lateral_position, overlapping, radar, target_lane_safe
from .membership import FormationTable, members
from .protocol import J_APPROACH, J_IN_POSITION, X_LEFT, Supervisor
from .setup import Setup

NO_CHANGE, WAITING, MOVING, FINISHED = range(4)  # a vehicle's lane change
FORGED_TYPE = {"fake-join-request": msg.REQUEST, "fake-gap-ready": msg.GAP_READY, "replayed-accept": msg.ACCEPT}


@dataclass
class ManoeuvreResult:
    """Recorded every ``setup.record_every`` steps (R instants), runs B, vehicles N."""

    time: np.ndarray  # (R,) [s]
    states: np.ndarray  # (R, B, N, 4) r, v, a, u
    y: np.ndarray  # (R, B, N) lateral position [m]
    phase: np.ndarray  # (R, B, N) supervisor phase (protocol.PHASES)
    pred: np.ndarray  # (R, B, N) predecessor each vehicle knows
    lead: np.ndarray  # (R, B, N) leader each vehicle knows
    min_gap: np.ndarray  # (B,) smallest bumper gap between laterally overlapping vehicles [m]
    collisions: np.ndarray  # (B,) onsets of contact
    done: np.ndarray  # (B, Q) step each manoeuvre completed, -1 if not
    aborted: np.ndarray  # (B, Q) step each manoeuvre aborted, -1 if not
    sent: np.ndarray  # (B, N) beacons sent carrying a manoeuvre message
    setup: Setup
    rejected: np.ndarray | None = None  # (B,) manoeuvre messages the protocol's checks refused
    first_rejected: np.ndarray | None = None  # (B,) the step of the first, -1 if none


def full_graph(n: int) -> tuple[Links, np.ndarray]:
    """Every link i <- j (i != j), and the table link[i, j] of their indices (-1 on the diagonal)."""
    links = Links.from_adjacency(np.ones((n, n)) - np.eye(n))
    table = np.full((n, n), -1, np.int64)
    table[links.receiver, links.sender] = np.arange(links.size)
    return links, table


def beacon_config(setup: Setup, n_links: int) -> BeaconConfig:
    period = int(round(setup.beacon_period / setup.dt))
    phase = (np.arange(setup.n) * period) // setup.n  # staggered senders
    q, lat = np.full(n_links, setup.loss), np.full(n_links, setup.latency)
    channel = LinkChannelParams(p=np.zeros(n_links), r=np.ones(n_links), loss_good=q, loss_bad=q.copy(),
                                latency_low=lat, latency_high=lat.copy())
    return BeaconConfig(period_steps=period, phase_steps=phase, channel=channel)


class _Run:
    """The loop's per-step state, and what the supervisor asks of it (protocol.Supervisor.step)."""

    def __init__(self, setup: Setup, n_runs: int):
        self.setup = setup
        n = setup.n
        road = setup.road
        self.formations = FormationTable(n_runs, setup.pred0, setup.lead0, 1 + 2 * len(setup.manoeuvres))
        self.version = np.zeros((n_runs, n), np.int64)
        self.pred, self.lead = self.formations.rows(self.version)
        self.old_lead = self.lead.copy()
        self.new_leader = np.zeros((n_runs, n), bool)
        self.y = np.broadcast_to(setup.lane * road.lane_width, (n_runs, n)).astype(float)
        self.target_lane = np.broadcast_to(setup.lane, (n_runs, n)).copy()
        self.change = np.zeros((n_runs, n), np.int64)
        self.change_y0 = self.y.copy()
        self.change_t0 = np.zeros((n_runs, n))
        self.cruise = np.broadcast_to(setup.cruise, (n_runs, n)).astype(float)
        self.approach_front = np.full((n_runs, n), -1, np.int64)
        self.approach_leader = np.zeros((n_runs, n), np.int64)  # the leader of the platoon approached
        self.lead_since = np.zeros((n_runs, n))
        self.lead_h0 = np.full((n_runs, n), setup.laws.split_headway)
        self.vehicle = np.arange(n)[None, :]
        self.distance = np.full((n_runs, n), np.inf)  # beacon distance to approach_front [m]
        # Join in the middle (PLEXE joindemo): joiner -> the vehicle it will follow; the
        # vehicle opening the gap follows its joiner meanwhile (-1: none).
        self.middle = {m.vehicle: m.behind for m in setup.manoeuvres if m.kind == "join-middle"}
        self.middle_joiner = np.isin(np.arange(n), list(self.middle))[None, :]
        self.opening_joiner = np.full((n_runs, n), -1, np.int64)
        # PLEXE joindemo's temporary platoon: the vehicles behind the opener take it as their
        # leader while it opens the gap (their CACC would hold the leader's speed otherwise).
        self.leader_override = np.full((n_runs, n), -1, np.int64)
        self.cooperative = np.zeros((n_runs, n), bool)  # its lane change checks the target lane with h_lc = 0
        # A vehicle of a platoon changing lane as a whole: h_lc = 0 to its own platoon only.
        self.platoon_change = np.zeros((n_runs, n), bool)
        self.lane_orders = {m.leader: m.lane for m in setup.manoeuvres if m.kind == "lane-change"}
        self.pred_gap = np.full((n_runs, n), np.inf)
        self.gap = np.full((n_runs, n), np.inf)

    # What the supervisor reads.
    def is_leader(self):
        return self.lead == self.vehicle

    def became_leader(self):
        return self.new_leader

    def in_position(self):
        p = self.setup.laws
        settled = (self.change == NO_CHANGE) | (self.change == FINISHED)
        at_back = settled & (lane_of(self.y, self.setup.road) == self.target_lane) & (
            self.distance < p.spacing + p.approach_margin)
        beside = self.distance < p.join_distance + 1.0  # PLEXE joindemo: alongside the gap, in its own lane
        return np.where(self.middle_joiner, beside, at_back)

    def out_of_lane(self):
        return self.change == FINISHED

    def joins_middle(self):
        return np.broadcast_to(self.middle_joiner, self.lead.shape)

    def gap_open(self):
        """PLEXE joindemo's test: the opener's gap to the vehicle ahead of the gap > 2 JOIN_DISTANCE + 2 m."""
        return self.pred_gap > 2.0 * self.setup.laws.join_distance + 2.0

    def follows_joiner(self):
        return (self.opening_joiner >= 0) & (self.pred == self.opening_joiner)

    def beacon_range(self) -> np.ndarray:
        """(B, N, N) |r_j - r_i| with r_j where i's freshest beacon of j puts it now (moved on
        by its speed over the age): how far i believes j to be [m]."""
        e = np.maximum(self.link, 0)
        f, age = self.view.sender, self.view.age
        there = f[POS][:, e] + f[SPD][:, e] * age[:, e]
        return np.abs(there - self.r[:, :, None])

    def beacon_gap(self, b: int, i: int, front: int, back: int) -> float:
        """The gap between ``front`` and ``back`` as vehicle i's beacons of the two put it [m]."""
        def at(j):
            e = self.link[i, j]
            return self.view.sender[POS, b, e] + self.view.sender[SPD, b, e] * self.view.age[b, e]
        return float(at(front) - self.setup.length[front] - at(back))

    def follower_of_known(self, b: int, vehicle: int) -> int:
        """The vehicle that follows ``vehicle`` in the formation ``vehicle`` knows (-1: none)."""
        pred, lead = self.formations.of(b, self.version[b, vehicle])
        behind = np.flatnonzero((pred == vehicle) & (lead == lead[vehicle]))
        return int(behind[0]) if behind.size else -1

    def last_member(self, b: int, leader: int) -> int:
        return members(*self.formations.of(b, self.version[b, leader]), leader)[-1]

    def ordered_lane(self, b, i) -> np.ndarray:
        """The target lane of the lane change of each (b, i)'s platoon."""
        return np.array([self.lane_orders[int(self.lead[bb, ii])] for bb, ii in zip(b, i)], np.int64)

    def lane_change_started(self):
        return self.platoon_change & ((self.change == MOVING) | (self.change == FINISHED))

    def follower_of(self, b: int, vehicle: int) -> int:
        pred, lead = self.formations.of(b)
        return int(np.flatnonzero((pred == vehicle) & (lead == lead[vehicle]))[0])

    # What the supervisor tells.
    def commit(self, b: int, by: int, pred: np.ndarray, lead: np.ndarray) -> None:
        v = self.formations.commit(b, pred, lead)
        self.version[b, by] = v
        self.pred[b, by], self.lead[b, by] = pred[by], lead[by]

    def approach_begins(self, where) -> None:
        for b, i in zip(*np.nonzero(where)):
            leader = self.lead_of_request(b, i)
            pred, lead = self.formations.of(b, self.version[b, i])
            self.approach_leader[b, i] = leader
            if i in self.middle:  # alongside the gap first, in its own lane; into it on the commit
                self.approach_front[b, i] = self.middle[i]
                continue
            self.approach_front[b, i] = members(pred, lead, leader)[-1]
            self.target_lane[b, i] = lane_of(self.y[b, leader], self.setup.road)
            if self.target_lane[b, i] != lane_of(self.y[b, i], self.setup.road):
                self.change[b, i] = WAITING

    def merge_begins(self, where) -> None:
        for b, i in zip(*np.nonzero(where)):
            self.target_lane[b, i] = lane_of(self.y[b, self.lead[b, i]], self.setup.road)
            self.change[b, i] = WAITING
            self.cooperative[b, i] = True
            self.approach_front[b, i] = -1

    def platoon_change_begins(self, where, lane) -> None:
        """Vehicles of a platoon changing lane: into ``lane`` once eq. (4) holds."""
        self.target_lane[where] = lane
        self.change[where] = WAITING
        self.platoon_change[where] = True

    def opening_begins(self, where) -> None:
        for b, i in zip(*np.nonzero(where)):
            self.opening_joiner[b, i] = next(j for j, p in self.middle.items() if p == self.pred[b, i])
            chain = members(*self.formations.of(b, self.version[b, i]), int(self.lead[b, i]))
            self.leader_override[b, chain[chain.index(i) + 1:]] = i

    def opening_ends(self, where) -> None:
        self.opening_joiner[where] = -1
        for b, i in zip(*np.nonzero(where)):
            self.leader_override[b][self.leader_override[b] == i] = -1

    def lead_of_request(self, b, i) -> int:
        return int(next(m.leader for m in self.setup.manoeuvres if m.vehicle == i))

    def leave_begins(self, where) -> None:
        road = self.setup.road
        for b, i in zip(*np.nonzero(where)):
            lane = int(lane_of(self.y[b, i], road))
            self.target_lane[b, i] = lane + 1 if lane + 1 < road.lanes else lane - 1
            self.change[b, i] = WAITING

    def left_lane(self, where) -> None:
        self.cruise[where] = np.maximum(self.speed[where] - self.setup.laws.leave_speed_drop, 0.0)

    def aborts(self, where) -> None:
        """A joiner that gives up stops approaching (it drives on its own lane and speed); an
        opener stops opening."""
        self.approach_front[where] = -1
        self.opening_ends(where & (self.opening_joiner >= 0))
        stays = where & self.platoon_change & (self.change == WAITING)  # a lane change not begun: cancelled
        if stays.any():
            self.change[stays] = NO_CHANGE
            self.target_lane[stays] = lane_of(self.y[stays], self.setup.road)

    # The loop's own steps.
    def adopt(self, heard: np.ndarray, k: int, state: np.ndarray) -> None:
        """Formation versions heard this step: a vehicle adopts the highest (its own row)."""
        self.speed = state[..., SPD]
        self.r = state[..., POS]
        newer = heard > self.version
        self.new_leader[:] = False
        if not newer.any():
            return
        self.old_lead = self.lead.copy()
        np.maximum(self.version, heard, out=self.version)
        self.pred, self.lead = self.formations.rows(self.version)
        self.new_leader = newer & (self.lead == self.vehicle) & (self.old_lead != self.vehicle)
        if self.new_leader.any():  # the split-off leader's time gap ramps from the one it has now
            self.lead_since[self.new_leader] = k * self.setup.dt
            v = np.maximum(state[..., SPD], 0.1)
            h0 = (self.gap - 2.0) / v
            self.lead_h0[self.new_leader] = np.clip(h0, 0.0, self.setup.laws.split_headway)[self.new_leader]

    def lanes(self, k: int, state: np.ndarray) -> None:
        """Start the lane changes whose target lane is safe (eq. 4); move the others along eq. (1)."""
        road, t = self.setup.road, k * self.setup.dt
        waiting = self.change == WAITING
        for i in np.flatnonzero(waiting.any(axis=0)):
            runs = np.flatnonzero(waiting[:, i])
            ego = np.full(runs.size, i)
            ok = np.empty(runs.size, bool)
            # A joiner into a gap its platoon opened for it: no time gap to the cooperating vehicles.
            whole = self.platoon_change[runs, i]
            for coop, check_road in ((False, road), (True, replace(road, safe_time_gap=0.0))):
                part = (self.cooperative[runs, i] == coop) & ~whole
                if part.any():
                    r = runs[part]
                    ok[part] = target_lane_safe(ego[part], self.target_lane[r, i], state[r, :, POS],
                                                state[r, :, SPD], self.y[r], self.setup.length, check_road)
            if whole.any():
                r = runs[whole]
                own = self.lead[r] == self.lead[r, i][:, None]
                ok[whole] = target_lane_safe(ego[whole], self.target_lane[r, i], state[r, :, POS], state[r, :, SPD],
                                             self.y[r], self.setup.length, road, coop_with=own)
            go = runs[ok]
            self.change[go, i] = MOVING
            self.change_t0[go, i] = t
            self.change_y0[go, i] = self.y[go, i]
        moving = self.change == MOVING
        if moving.any():
            y1 = self.target_lane * road.lane_width
            self.y = np.where(moving, lateral_position(self.change_y0, y1, self.change_t0, road.change_duration, t),
                              self.y)
            self.change[moving & (t >= self.change_t0 + road.change_duration)] = FINISHED

    def command(self, k: int, state: np.ndarray, view, phase: np.ndarray, alpha) -> np.ndarray:
        s, p = self.setup, self.setup.laws
        n_runs = state.shape[0]
        runs = np.arange(n_runs)[:, None]
        ages = view.age  # (B, E), computed once
        r, v = state[..., POS], state[..., SPD]
        self.speed = v
        self.over = overlapping(self.y, s.road)  # lateral overlap, also for the collision check
        gap_r, v_ahead, seen = radar(r, v, self.y, s.length, s.road, self.over)
        self.gap = gap_r

        def received(of):
            """(F, B, N) beacon fields of vehicle of[b, i] as i knows them, and their age (B, N)."""
            e = self.link[self.vehicle, np.maximum(of, 0)]
            e = np.maximum(e, 0)
            return view.sender[:, runs, e], ages[runs, e]

        def beacon_distance(of, fields, age):
            """Bumper distance to vehicle of[b, i] from its beacon, moved on by its speed over the age [m]."""
            return fields[POS] + fields[SPD] * age - s.length[np.maximum(of, 0)] - r

        front, front_age = received(self.pred)
        leader, _ = received(np.where(self.leader_override >= 0, self.leader_override, self.lead))
        # The radar's gap where it sees the predecessor; else (it is in another lane, or
        # someone is between) the distance from the predecessor's beacon.
        member_gap = np.where(seen == self.pred, gap_r, beacon_distance(self.pred, front, front_age))
        self.pred_gap = np.where(self.pred >= 0, member_gap, np.inf)
        u_member = laws.cacc(alpha, p.spacing, member_gap, v, front, leader)
        opening = self.opening_joiner >= 0
        if opening.any():  # PLEXE joindemo: the opener follows the joiner at JOIN_DISTANCE (faked CACC)
            joiner, joiner_age = received(self.opening_joiner)
            d = beacon_distance(self.opening_joiner, joiner, joiner_age)
            u_member = np.where(opening, laws.cacc(alpha, p.join_distance, d, v, joiner, leader), u_member)

        target, age = received(self.approach_front)
        self.distance = np.where(self.approach_front >= 0, beacon_distance(self.approach_front, target, age), np.inf)
        approaching = (phase == J_APPROACH) | (phase == J_IN_POSITION)
        u_join = np.inf
        if approaching.any():
            head, _ = received(self.approach_leader)
            spacing = np.where(self.middle_joiner, p.join_distance, p.approach_spacing)
            u_join = np.minimum(laws.cacc(alpha, spacing, self.distance, v, target, head),
                                laws.cruise(p, v, head[SPD] + p.approach_extra_speed))

        t = k * s.dt
        ramp = np.clip((t - self.lead_since) / p.split_ramp, 0.0, 1.0)
        headway = np.where(self.vehicle == 0, p.acc_headway, self.lead_h0 + (p.split_headway - self.lead_h0) * ramp)
        u_leader = laws.acc(p, gap_r, v, v_ahead, self.cruise, np.maximum(headway, 0.05))
        u_outside = laws.acc(p, gap_r, v, v_ahead, self.cruise, p.acc_headway)

        is_member = (self.pred >= 0) & (phase != X_LEFT)
        u = np.where(is_member, u_member, u_outside)
        u = np.where(self.is_leader(), u_leader, u)
        u = np.where(approaching & ~is_member, u_join, u)
        return u


def simulate(setup: Setup, keys: list[RunKey], plant=None) -> ManoeuvreResult:
    """Every replica in ``keys`` at once: the manoeuvres of ``setup`` over the lossy beacon channel.

    ``plant``: what moves the vehicles instead of the exact lag model (``command`` and
    ``advance`` as the integrators of vehicles/dynamics.py); one with a ``steer(k, run)``
    method also moves them across the road: called after the lane changes of step k are
    decided, it may set ``run.y`` (the SUMO co-simulation, manoeuvres/sumo.py)."""
    setup.validate()
    n, n_runs, dt, K = setup.n, len(keys), setup.dt, setup.n_steps
    links, table = full_graph(n)
    config = beacon_config(setup, links.size)
    state0 = np.zeros((n_runs, n, 4))
    state0[..., POS], state0[..., SPD] = setup.position, setup.speed
    network = BeaconNetwork(config, links, keys, dt, state0, K)
    history = StateHistory(network.history_depth, state0)
    ring = msg.MessageRing(network.history_depth, n_runs, n)
    integrator = ZeroOrderHold(setup.lag, dt, setup.u_min, setup.u_max) if plant is None else plant
    steer = getattr(integrator, "steer", None)
    run = _Run(setup, n_runs)
    run.link = table
    sup = Supervisor(n_runs, n, setup.manoeuvres, dt, setup.timeouts, setup.defenses, setup.max_members)
    forged = [(Schedule(a.start, a.stop), a, FORGED_TYPE[a.kind]) for a in setup.attacks]
    alpha = laws.cacc_gains(setup.laws)
    leader_u = setup.leader_accel + setup.leader_gain * setup.leader_speed

    every = setup.record_every
    rows = K // every + 1
    rec = {name: np.empty((rows, n_runs, n) + extra, dtype)
           for name, extra, dtype in (("states", (4,), float), ("y", (), float), ("phase", (), np.int64),
                                      ("pred", (), np.int64), ("lead", (), np.int64))}
    min_gap = np.full(n_runs, np.inf)
    collisions = np.zeros(n_runs, np.int64)
    in_contact = np.zeros((n_runs, n, n), bool)
    upper = np.triu(np.ones((n, n), bool), 1)
    previous_gen = np.zeros((n_runs, links.size), np.int64)
    period, phase_steps = config.period_steps, config.phase_steps

    state = history.slot(0)
    for k in range(K + 1):
        kind, to, nonce = sup.outgoing()
        for schedule, a, carried_type in forged:  # the attacks' messages replace the sender's own
            if schedule.active(k * dt):
                kind[:, a.sender], to[:, a.sender], nonce[:, a.sender] = carried_type, a.to, a.nonce
        ring.write(k, kind, to, run.version, nonce)
        sup.count_sent((k - phase_steps) % period == 0)
        view = network.step(k, history)
        arrived, carried = ring.delivered(view.gen_step, previous_gen, links.sender)
        previous_gen = np.array(view.gen_step, np.int64)
        box, nonce_box, heard = msg.inbox(arrived, carried, links.receiver, links.sender, n)
        run.adopt(heard, k, state)
        run.view = view
        sup.step(k, box, run, nonce_box)
        run.lanes(k, state)
        if steer is not None:
            steer(k, run)
        u = run.command(k, state, view, sup.phase, alpha)
        u[:, 0] = leader_u[k] - setup.leader_gain * state[:, 0, SPD]
        u = integrator.command(state, u)

        gaps = bumper_gaps(state[..., POS], setup.length)
        over = run.over
        np.minimum(min_gap, np.where(over, gaps, np.inf).min(axis=(1, 2)), out=min_gap)
        contact = over & (gaps <= 0.0) & upper
        collisions += (contact & ~in_contact).sum(axis=(1, 2))
        in_contact = contact
        if k % every == 0:
            row = k // every
            rec["states"][row] = state
            rec["states"][row, ..., CTL] = u
            rec["y"][row], rec["phase"][row] = run.y, sup.phase
            rec["pred"][row], rec["lead"][row] = run.pred, run.lead
        if k < K:
            following = history.slot(k + 1)
            following[..., :3] = integrator.advance(state, u, u, None)
            following[..., CTL] = u
            state = following
    return ManoeuvreResult(time=np.arange(rows) * every * dt, min_gap=min_gap, collisions=collisions,
                           done=sup.done, aborted=sup.aborted, sent=sup.sent, setup=setup, rejected=sup.rejected,
                           first_rejected=sup.first_rejected, **rec)
