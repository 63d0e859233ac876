"""The manoeuvre loop: the closed-loop tick on a road with lanes, with membership that
changes during the run (docs/manoeuvres.md), for every run at once.

Per step k: messages of step k into the ring -> beacons over the full graph -> messages
delivered, formation versions adopted -> supervisor -> lane changes -> laws selected per
vehicle -> leader command, saturation -> collisions -> record -> integrator. Everything
but the supervisor (protocol.py, numpy over the runs) is the compiled tick of tick.py,
which runs the steps in between, block by block of the channel's decisions (drawn as the
fixed platoon's compiled engine draws them: engine/compiled/plan.BeaconPlan).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.arrays import link_ends, owned
from ..core.history import POS, SPD
from ..core.rng import RunKey
from ..network.beacons import BeaconConfig
from ..network.channel import LinkChannelParams
from ..network.topology import Links
from ..vehicles.dynamics import ZeroOrderHold
from . import laws
from . import messages as msg
from . import tick
from .lanes import lane_of
from .membership import FormationTable, members
from .protocol import CARRIES, J_APPROACH, J_IN_POSITION, X_LEFT, Supervisor
from .setup import Setup
from .tick import FINISHED, MOVING, NO_CHANGE, WAITING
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
        self.target_lane = np.broadcast_to(setup.lane, (n_runs, n)).astype(np.int64)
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
        self.coop = np.zeros((n_runs, n), bool)  # the lane check's scratch (tick.lanes)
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
        there = f[:, e, POS] + f[:, e, SPD] * age[:, e]
        return np.abs(there - self.r[:, :, None])

    def beacon_gap(self, b: int, i: int, front: int, back: int) -> float:
        """The gap between ``front`` and ``back`` as vehicle i's beacons of the two put it [m]."""
        def at(j):
            e = self.link[i, j]
            return self.view.sender[b, e, POS] + self.view.sender[b, e, SPD] * self.view.age[b, e]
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


def simulate(setup: Setup, keys: list[RunKey]) -> ManoeuvreResult:
    """Every replica in ``keys`` at once: the manoeuvres of ``setup`` over the lossy beacon channel."""
    from ..engine.compiled.network import Beacons, Payload, View
    from ..engine.compiled.plan import BeaconPlan, block_length

    setup.validate()
    n, n_runs, dt, K = setup.n, len(keys), setup.dt, setup.n_steps
    links, table = full_graph(n)
    E = links.size
    config = beacon_config(setup, E)
    plan = BeaconPlan(config, links, keys, dt)
    depth = plan.max_delay + 1
    state0 = np.zeros((n_runs, n, 4))
    state0[..., POS], state0[..., SPD] = setup.position, setup.speed
    history = owned(np.repeat(state0[:, None], depth, axis=1))  # (B, depth, N, 4), step k in slot k % depth
    view = View(owned(state0[:, links.sender]), owned(state0[:, links.receiver]), np.zeros((n_runs, E)),
                np.zeros((n_runs, 2 * E), np.uint64), np.zeros((n_runs, 1), np.int64))
    pending = np.full((n_runs, E, depth), -1, np.int64)
    queue, queue_count = np.zeros((n_runs, depth, E), np.uint64), np.zeros((n_runs, depth), np.int64)
    fresh = np.zeros((n_runs, E), np.int64)
    radio = (np.zeros((n_runs, E), np.int64), np.zeros((n_runs, E), np.int64), np.zeros((n_runs, E)))
    no_attack = Payload(np.zeros(0, np.int64), np.zeros((0, E), np.bool_), np.zeros((0, 4)), np.zeros(0, np.int64),
                        np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64),
                        np.zeros((n_runs, 0, 0)), np.zeros((n_runs, 0), np.int64))

    run = _Run(setup, n_runs)
    run.link = table
    sup = Supervisor(n_runs, n, setup.manoeuvres, dt, setup.timeouts, setup.defenses, setup.max_members)
    forged = setup.attacks
    messages = tick.Messages(
        msg.empty_ring(depth, n_runs, n), owned(CARRIES, np.int64), owned(config.phase_steps, np.int64),
        int(config.period_steps), owned([a.sender for a in forged], np.int64), owned([a.to for a in forged], np.int64),
        owned([FORGED_TYPE[a.kind] for a in forged], np.int64), owned([a.nonce for a in forged], np.int64),
        owned([(a.start, a.stop, 0.0, 0.0) for a in forged]).reshape(-1, 4), np.zeros((n_runs, n, n), np.int64),
        np.zeros((n_runs, n, n), np.int64), np.zeros((n_runs, n), np.int64), sup.sent)
    machines = tick.Machines(sup.phase, sup.peer, sup.nonce, sup.start)
    f = run.formations
    formations = tick.Formations(f.pred, f.lead, run.version, run.pred, run.lead, run.old_lead, run.new_leader,
                                 run.lead_since, run.lead_h0)
    lane_changes = tick.Lanes(run.y, run.target_lane, run.change, run.change_y0, run.change_t0, run.cooperative,
                              run.platoon_change, run.coop)
    drive = tick.Drive(table, owned(setup.length), run.cruise, run.approach_front, run.approach_leader,
                       run.opening_joiner, run.leader_override, owned(run.middle_joiner[0], np.bool_), run.gap,
                       run.distance, run.pred_gap)
    p, road = setup.laws, setup.road
    params = tick.Params(laws.cacc_gains(p), float(p.spacing), float(p.join_distance), float(p.approach_spacing),
                         float(p.approach_extra_speed), float(p.acc_headway), float(p.split_headway),
                         float(p.split_ramp), float(p.acc_lambda), float(p.cc_kp), float(p.cc_decel),
                         float(p.cc_accel), float(road.lane_width), float(road.vehicle_width),
                         float(road.change_duration), float(road.safe_standstill), float(road.safe_time_gap),
                         J_APPROACH, J_IN_POSITION, X_LEFT)
    plant, zoh, _ = ZeroOrderHold(setup.lag, dt, setup.u_min, setup.u_max).kernel_arrays()
    leader_u = owned(setup.leader_accel + setup.leader_gain * setup.leader_speed)

    every = setup.record_every
    rows = K // every + 1
    outcome = tick.Outcome(np.full(n_runs, np.inf), np.zeros(n_runs, np.int64), np.zeros((n_runs, n, n), bool), every,
                           np.empty((rows, n_runs, n, 4)), np.empty((rows, n_runs, n)),
                           np.empty((rows, n_runs, n), np.int64), np.empty((rows, n_runs, n), np.int64),
                           np.empty((rows, n_runs, n), np.int64))
    u = np.zeros((n_runs, n))
    block = block_length(n_runs, plan.period, E * 4 / plan.period, K)
    ends = link_ends(links)

    k, k0, k1, drive_first = 0, 0, 0, False
    while True:
        if k == k1:  # the channel's decisions of the next block
            k0, k1 = k, min(k + block, K + 1)
            decisions, uniforms = plan.decisions(k0, k1)
            beacons = Beacons(plan.phase_start, plan.phase_links, *plan.sending(k0, k1), decisions, pending, queue,
                              queue_count, fresh, uniforms, plan.pdr, plan.pdr_inv_step, *radio)
        k, why = tick.advance(k, k0, k1, K, drive_first, dt, history, ends, view, beacons, no_attack,
                              messages, machines, formations, lane_changes, drive, params, leader_u,
                              float(setup.leader_gain), plant, zoh, u, outcome)
        if why == tick.FINISHED_RUN:
            break
        drive_first = why == tick.NEED_SUPERVISOR
        if drive_first:
            state = history[:, k % depth]
            run.view, run.r, run.speed = view, state[..., POS], state[..., SPD]
            sup.step(k, messages.box, run, messages.nonce_box)
            k += 1
    return ManoeuvreResult(time=np.arange(rows) * every * dt, states=outcome.states, y=outcome.y, phase=outcome.phase,
                           pred=outcome.pred, lead=outcome.lead, min_gap=outcome.min_gap,
                           collisions=outcome.collisions, done=sup.done, aborted=sup.aborted, sent=sup.sent,
                           setup=setup, rejected=sup.rejected, first_rejected=sup.first_rejected)
