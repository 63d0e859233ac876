"""The manoeuvre supervisor: one state machine per run and vehicle (docs/manoeuvres.md).

Each step: the messages delivered this step (``inbox``) move the machines; a machine
whose deadline passes aborts. A machine's phase decides the message its beacons carry
(repeated in every beacon until the phase changes: the retransmission) and, in the
loop, which law drives the vehicle. Commits (the formation's next version) happen in
the few runs that reach one, one run at a time.
"""

from __future__ import annotations

import numpy as np

from . import membership as fm
from . import messages as msg

# Phases. J_ joiner (a merge's rear leader too), L_ leader, X_ leaver, S_ the vehicle a
# platoon splits at, F_ the vehicle opening a gap, P_ a vehicle of a platoon changing lane.
(IDLE, J_REQUEST, J_APPROACH, J_IN_POSITION, J_DONE, L_WAIT_POSITION, L_WAIT_DONE, ABORTING, X_REQUEST, X_CHANGING,
 X_LEFT, L_WAIT_LEFT, L_SPLIT, S_DONE, L_OPEN_GAP, F_OPENING, F_READY, J_MERGING, P_WAIT, P_ORDER, P_LAST, P_DONE,
 L_WAIT_LANES, L_REFUSING) = range(24)
PHASES = ("idle", "j-request", "j-approach", "j-in-position", "j-done", "l-wait-position", "l-wait-done", "aborting",
          "x-request", "x-changing", "x-left", "l-wait-left", "l-split", "s-done", "l-open-gap", "f-opening", "f-ready",
          "j-merging", "p-wait", "p-order", "p-last", "p-done", "l-wait-lanes", "l-refusing")
# What each phase's beacons carry (addressed to the machine's peer).
CARRIES = np.array([msg.NONE, msg.REQUEST, msg.NONE, msg.IN_POSITION, msg.DONE, msg.ACCEPT, msg.COMMIT, msg.ABORT,
                    msg.LEAVE, msg.NONE, msg.LEFT, msg.ACCEPT, msg.SPLIT, msg.DONE, msg.OPEN_GAP, msg.NONE,
                    msg.GAP_READY, msg.NONE, msg.NONE, msg.LANE_CHANGE, msg.NONE, msg.DONE, msg.NONE, msg.REJECT])
# Phases whose machine waits for its peer; the others end on their own deadline.
LINGER = (J_DONE, ABORTING, S_DONE, P_DONE, L_REFUSING)
IS_LINGER = np.isin(np.arange(len(PHASES)), LINGER)  # phase -> bool, a lookup instead of np.isin per step


class Supervisor:
    """State per (run, vehicle): phase, peer (the vehicle the manoeuvre is with), deadline [step],
    and per (run, manoeuvre) its outcome: done/abort step (-1 until then)."""

    def __init__(self, n_runs: int, n: int, manoeuvres, dt: float, timeouts, defenses=None, max_members: int = 0):
        self.phase = np.zeros((n_runs, n), np.int64)
        self.peer = np.full((n_runs, n), -1, np.int64)
        self.deadline = np.zeros((n_runs, n), np.int64)
        self.manoeuvres = manoeuvres
        self.start = np.array([int(round(m.at / dt)) for m in manoeuvres], np.int64)
        self.done = np.full((n_runs, len(manoeuvres)), -1, np.int64)
        self.aborted = np.full((n_runs, len(manoeuvres)), -1, np.int64)
        self.of_vehicle = {m.vehicle: q for q, m in enumerate(manoeuvres)}
        self.middle = {m.vehicle: m.behind for m in manoeuvres if m.kind == "join-middle"}  # joiner -> behind
        self.merging = {m.vehicle for m in manoeuvres if m.kind == "merge"}  # rear platoons' leaders
        self.joiner_of: dict[tuple[int, int], int] = {}  # (run, leader) -> the joiner whose gap opens
        self.steps = {name: int(round(getattr(timeouts, name) / dt)) for name in ("reply", "position", "join", "linger")}
        self.sent = np.zeros((n_runs, n), np.int64)  # beacons sent carrying a manoeuvre message
        # A request's nonce (its machine's start step + 1), echoed by the leader's answer.
        self.nonce = np.zeros((n_runs, n), np.int64)
        self.defenses, self.max_members = defenses, max_members
        self.checks = defenses is not None and defenses.checks
        self.rejected = np.zeros(n_runs, np.int64)  # manoeuvre messages the checks refused
        self.first_rejected = np.full(n_runs, -1, np.int64)  # the step of the first [step]

    def _reject(self, where: np.ndarray) -> None:
        """Messages refused by a check (``where``: any shape with the runs first)."""
        count = where.reshape(where.shape[0], -1).sum(axis=1)
        self.first_rejected[(count > 0) & (self.first_rejected < 0)] = self._k
        self.rejected += count

    @staticmethod
    def _size_after(ctx, b, leader, requester) -> int:
        """Vehicles in ``leader``'s platoon once ``requester`` (a joiner, or a rear platoon's
        leader with its members) is in."""
        pred, lead = ctx.formations.of(b)
        theirs = fm.members(pred, lead, int(requester)) if lead[requester] == requester else [requester]
        return len(fm.members(pred, lead, int(leader))) + len(theirs)

    def _go(self, where, phase, deadline_steps, k, peer=None):
        self.phase[where] = phase
        self.deadline[where] = k + deadline_steps
        if peer is not None:
            self.peer[where] = peer

    def _outcome(self, runs, vehicles, table):
        for b, i in zip(runs, vehicles):
            q = self.of_vehicle.get(int(i))
            if q is not None and self.done[b, q] < 0 and self.aborted[b, q] < 0:
                table[b, q] = self._k

    def step(self, k: int, box: np.ndarray, ctx, nonce_box: np.ndarray | None = None) -> None:
        """Advance every machine by one step. ``box`` (B, N, N): the type of the message
        delivered this step from j to i, ``nonce_box`` its nonce; ``ctx``: the loop
        (formations, what vehicles know, lane changes, the beacon view)."""
        self._k = k
        ph, peer = self.phase, self.peer
        if not (self.start == k).any() and not box.any() and not ph.any() and not ctx.new_leader.any():
            return  # nothing starts, nothing heard, every machine idle: nothing can move
        runs_n = np.arange(ph.shape[0])[:, None]
        from_peer = box[runs_n, np.arange(ph.shape[1])[None, :], np.maximum(peer, 0)]
        from_peer = np.where(peer >= 0, from_peer, msg.NONE)
        if nonce_box is None:
            nonce_box = np.zeros_like(box)
        nonce_from_peer = nonce_box[runs_n, np.arange(ph.shape[1])[None, :], np.maximum(peer, 0)]
        s = self.steps

        # Manoeuvres that start now.
        for q, m in enumerate(self.manoeuvres):
            if self.start[q] != k:
                continue
            if m.kind in ("join-back", "join-middle", "merge"):
                self._go((slice(None), m.vehicle), J_REQUEST, s["reply"], k, m.leader)
                self.nonce[:, m.vehicle] = k + 1
            elif m.kind == "leave":
                self._go((slice(None), m.vehicle), X_REQUEST, s["reply"], k, m.leader)
                self.nonce[:, m.vehicle] = k + 1
            elif m.kind == "lane-change":  # the leader first, each follower on its predecessor's order
                for b in range(ph.shape[0]):
                    self._go((b, m.vehicle), P_WAIT, s["position"], k, ctx.follower_of_known(b, m.vehicle))
                ctx.platoon_change_begins((slice(None), m.vehicle), m.lane)
            else:  # split: the leader commits at once, then waits for S to confirm
                for b in range(ph.shape[0]):
                    ctx.commit(b, m.leader, *fm.split(*ctx.formations.of(b), m.vehicle))
                self._go((slice(None), m.leader), L_SPLIT, s["reply"], k, m.vehicle)

        abort_from_peer = from_peer == msg.ABORT

        # Leaders: an idle leader accepts the first request or leave it hears (a request
        # only from a sender its beacons put within range; beyond the platoon's size, REJECT).
        idle_leader = (ph == IDLE) & ctx.is_leader()
        for kind, phase in ((msg.REQUEST, L_WAIT_POSITION), (msg.LEAVE, L_WAIT_LEFT)):
            asking = idle_leader & (box == kind).any(axis=2)
            if asking.any():
                hear = box == kind
                if kind == msg.REQUEST and self.checks:
                    far = hear & idle_leader[..., None] & (ctx.beacon_range() > self.defenses.request_range)
                    self._reject(far)
                    hear = hear & ~far
                    asking = idle_leader & hear.any(axis=2)
                b, i = np.nonzero(asking)
                first = np.argmax(hear[b, i], axis=1)
                self.nonce[b, i] = nonce_box[b, i, first]
                if kind == msg.REQUEST and self.max_members:
                    full = np.array([self._size_after(ctx, bb, ii, jj) > self.max_members
                                     for bb, ii, jj in zip(b, i, first)], bool)
                    self._go((b[full], i[full]), L_REFUSING, s["linger"], k, first[full])
                    b, i, first = b[~full], i[~full], first[~full]
                self._go((b, i), phase, s["position"], k, first)
                idle_leader = idle_leader & ~asking

        # Joiner: an ACCEPT counts only with the nonce of its own request (a replayed one does not).
        w = (ph == J_REQUEST) & (from_peer == msg.ACCEPT)
        if self.checks and w.any():
            stale = w & (nonce_from_peer != self.nonce)
            self._reject(stale)
            w = w & ~stale
        refused = (ph == J_REQUEST) & (from_peer == msg.REJECT)
        if refused.any():
            self._outcome(*np.nonzero(refused), self.aborted)
            self._go(refused, IDLE, 0, k)
        if w.any():
            self._go(w, J_APPROACH, s["position"], k)
            ctx.approach_begins(w)
        w = (ph == J_APPROACH) & ctx.in_position()
        # In the middle the commit waits for the gap to open: the position timeout, not T_join.
        self._go(w & ~ctx.joins_middle(), J_IN_POSITION, s["join"], k)
        self._go(w & ctx.joins_middle(), J_IN_POSITION, s["position"], k)
        w = (ph == J_IN_POSITION) & (ctx.lead == peer)
        middle = ctx.joins_middle()
        if (w & middle).any():  # in the formation: now into the gap
            self._go(w & middle, J_MERGING, s["position"], k)
            ctx.merge_begins(w & middle)
        self._go(w & ~middle, J_DONE, s["linger"], k)
        w = (ph == J_MERGING) & ctx.out_of_lane()  # its lane change has finished
        self._go(w, J_DONE, s["linger"], k)

        # Leader of a join: at the back it commits; in the middle it first has the gap opened.
        w = (ph == L_WAIT_POSITION) & (from_peer == msg.IN_POSITION)
        for b, i in zip(*np.nonzero(w)):
            joiner = int(peer[b, i])
            if joiner in self.middle:
                continue
            formed = fm.merge if joiner in self.merging else fm.join_back
            ctx.commit(b, i, *formed(*ctx.formations.of(b), joiner, i))
        if w.any():
            b, i = np.nonzero(w)
            to_middle = np.array([int(j) in self.middle for j in peer[w]])
            if to_middle.any():  # L_OPEN_GAP: OPEN_GAP to the vehicle behind the join position
                bm, im = b[to_middle], i[to_middle]
                opener = np.array([ctx.follower_of(bb, self.middle[int(peer[bb, ii])]) for bb, ii in zip(bm, im)])
                for bb, ii in zip(bm, im):
                    self.joiner_of[(int(bb), int(ii))] = int(peer[bb, ii])
                self._go((bm, im), L_OPEN_GAP, s["position"], k, opener)
            self._go((b[~to_middle], i[~to_middle]), L_WAIT_DONE, s["join"], k)
        # The vehicle behind the join position opens the gap, then says so.
        opening = (ph == IDLE) & (box == msg.OPEN_GAP).any(axis=2)
        if opening.any():
            b, i = np.nonzero(opening)
            self._go((b, i), F_OPENING, s["position"], k, np.argmax(box[b, i] == msg.OPEN_GAP, axis=1))
            ctx.opening_begins(opening)
        w = (ph == F_OPENING) & ctx.gap_open()
        self._go(w, F_READY, s["position"], k)
        w = ((ph == F_OPENING) | (ph == F_READY)) & ctx.follows_joiner()  # it knows the new formation
        if w.any():
            ctx.opening_ends(w)
        self._go(w, IDLE, 0, k)
        w = (ph == L_OPEN_GAP) & (from_peer == msg.GAP_READY)
        if self.checks and w.any():  # believed only if the beacons of the two vehicles agree
            need = 2.0 * ctx.setup.laws.join_distance + 2.0 - self.defenses.gap_tolerance
            for b, i in zip(*np.nonzero(w)):
                joiner = self.joiner_of[(int(b), int(i))]
                if ctx.beacon_gap(b, i, self.middle[joiner], int(peer[b, i])) < need:
                    w[b, i] = False
                    self._reject(np.eye(ph.shape[0], dtype=bool)[b][:, None])
        for b, i in zip(*np.nonzero(w)):
            joiner = self.joiner_of[(int(b), int(i))]
            ctx.commit(b, i, *fm.join_middle(*ctx.formations.of(b), joiner, self.middle[joiner]))
            peer[b, i] = joiner
        self._go(w, L_WAIT_DONE, s["join"], k)
        w = (ph == L_WAIT_DONE) & (from_peer == msg.DONE)
        if w.any():
            self._outcome(np.nonzero(w)[0], peer[w], self.done)
        self._go(w, IDLE, 0, k)
        w = (ph == L_WAIT_DONE) & abort_from_peer  # the joiner gave up after the commit: take it out
        for b, i in zip(*np.nonzero(w)):
            ctx.commit(b, i, *fm.leave(*ctx.formations.of(b), peer[b, i]))

        # Leaver.
        w = (ph == X_REQUEST) & (from_peer == msg.ACCEPT)
        if self.checks and w.any():
            stale = w & (nonce_from_peer != self.nonce)
            self._reject(stale)
            w = w & ~stale
        if w.any():
            self._go(w, X_CHANGING, s["position"], k)
            ctx.leave_begins(w)
        w = (ph == X_CHANGING) & ctx.out_of_lane()
        if w.any():
            self._go(w, X_LEFT, s["position"], k)
            ctx.left_lane(w)
        w = (ph == X_LEFT) & (ctx.lead == -1)
        self._go(w, IDLE, 0, k)
        w = (ph == L_WAIT_LEFT) & (from_peer == msg.LEFT)
        for b, i in zip(*np.nonzero(w)):
            ctx.commit(b, i, *fm.leave(*ctx.formations.of(b), peer[b, i]))
        if w.any():
            self._outcome(np.nonzero(w)[0], peer[w], self.done)
        self._go(w, IDLE, 0, k)

        # Split: S confirms once it knows it leads; the leader ends on S's DONE.
        w = (ph == IDLE) & ctx.became_leader()
        if w.any():
            b, i = np.nonzero(w)
            self._go((b, i), S_DONE, s["linger"], k, ctx.old_lead[b, i])
        w = (ph == L_SPLIT) & (from_peer == msg.DONE)
        if w.any():
            self._outcome(np.nonzero(w)[0], peer[w], self.done)
        self._go(w, IDLE, 0, k)

        # Whole-platoon lane change, front to back: a vehicle whose lateral move has begun
        # orders its follower (LANE_CHANGE in every beacon until its move ends); the last one
        # tells the leader (DONE), who ends the manoeuvre.
        ordered = (ph == IDLE) & (box[runs_n, np.arange(ph.shape[1])[None, :], np.maximum(ctx.pred, 0)]
                                  == msg.LANE_CHANGE) & (ctx.pred >= 0)
        if ordered.any():
            b, i = np.nonzero(ordered)
            self._go((b, i), P_WAIT, s["position"], k, ctx.lead[b, i])
            ctx.platoon_change_begins((b, i), ctx.ordered_lane(b, i))
        w = (ph == P_WAIT) & ctx.lane_change_started()
        if w.any():
            b, i = np.nonzero(w)
            follower = np.array([ctx.follower_of_known(bb, ii) for bb, ii in zip(b, i)], np.int64)
            last = follower < 0
            self._go((b[~last], i[~last]), P_ORDER, s["position"], k, follower[~last])
            self._go((b[last], i[last]), P_LAST, s["position"], k, ctx.lead[b[last], i[last]])
        done_moving = ctx.out_of_lane()
        w = (ph == P_ORDER) & done_moving
        if w.any():
            leading = w & ctx.is_leader()
            self._go(w & ~leading, IDLE, 0, k)
            b, i = np.nonzero(leading)  # the leader waits for the last vehicle's DONE
            self._go((b, i), L_WAIT_LANES, s["position"], k,
                     np.array([ctx.last_member(bb, ii) for bb, ii in zip(b, i)], np.int64))
        w = (ph == P_LAST) & done_moving
        self._go(w, P_DONE, s["linger"], k)
        w = (ph == L_WAIT_LANES) & (from_peer == msg.DONE)
        if w.any():
            self._outcome(*np.nonzero(w), self.done)
        self._go(w, IDLE, 0, k)

        # An abort heard from the peer ends a waiting machine; an expired one aborts (or,
        # lingering, simply ends).
        w = abort_from_peer & ~IS_LINGER[ph] & (ph != IDLE) & (ph != L_WAIT_DONE)
        if w.any():
            self._outcome(*np.nonzero(w), self.aborted)
            b, i = np.nonzero(w)
            self._outcome(b, peer[w], self.aborted)
            self._go(w, IDLE, 0, k)
        # Deadlines set this step lie ahead: only the machines that did not move can expire.
        expired = (k >= self.deadline) & (ph != IDLE)
        lingering = IS_LINGER[ph]
        self._go(expired & lingering, IDLE, 0, k)
        gives_up = expired & ~lingering & (ph != IDLE)
        if gives_up.any():
            b, i = np.nonzero(gives_up)
            for bb, ii in zip(b, i):  # a leader that committed a join but never heard DONE takes the joiner out
                if ph[bb, ii] == L_WAIT_DONE and int(peer[bb, ii]) not in self.merging:
                    ctx.commit(bb, ii, *fm.leave(*ctx.formations.of(bb), peer[bb, ii]))
            self._outcome(b, i, self.aborted)
            self._outcome(b, peer[gives_up], self.aborted)
            ctx.aborts(gives_up)
            self._go(gives_up, ABORTING, s["linger"], k)
