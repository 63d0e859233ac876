"""The manoeuvre supervisor: one state machine per run and vehicle (docs/manoeuvres.md).

Each step: the messages delivered this step (the inbox) move the machines; a machine
whose deadline passes aborts. A machine's phase decides the message its beacons carry
(repeated in every beacon until the phase changes: the retransmission) and, in the
loop, which law drives the vehicle. Commits write the formation's next version.

:func:`supervise` is one run's step, a part of the compiled tick (tick.py). Its stages
run in a fixed order, each over the vehicles, and a machine moved by one stage is seen
in its new phase by the next (a joiner accepted at step k may be in position at k). The
helpers it calls at many places are kernels, not parts: compiled once and inlined by
LLVM, not copied into the tick at each call by Numba (which made the tick's compilation
take 3 GB and ~110 s of CPU).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..core.arrays import owned
from ..core.history import POS, SPD
from ..core.kernels import kernel, maximum, part, round_half_even
from . import membership as fm
from . import messages as msg
from .lanes import FINISHED, MOVING, NO_CHANGE, WAITING
from .residuals import gap_residual, nonce_residual, request_residual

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
IS_LINGER = np.isin(np.arange(len(PHASES)), LINGER)  # phase -> bool
JOIN_BACK, JOIN_MIDDLE, LEAVE, SPLIT, MERGE, LANE_CHANGE = range(6)  # setup.KINDS
KIND_CODES = {"join-back": JOIN_BACK, "join-middle": JOIN_MIDDLE, "leave": LEAVE, "split": SPLIT, "merge": MERGE,
              "lane-change": LANE_CHANGE}
NO_FAULT, TABLE_FULL, INCONSISTENT = range(3)  # Machines.fault

# Per (run, vehicle): phase, peer (the vehicle the manoeuvre is with), deadline [step],
# nonce (a request's: its machine's start step + 1, echoed by the leader's answer),
# sent (beacons sent carrying a manoeuvre message), joiner_of (a leader's joiner whose gap
# opens); per (run, manoeuvre) done/aborted (its step, -1 until then); per run rejected
# (messages the checks refused), first_rejected (its step), top (the formation table's
# newest version), fault (NO_FAULT, or what stopped the run), present (the phases a step
# may find, a bit each); scratch (B, N): from_peer, nonce_from_peer (what the peer
# delivered this step), mark, mark2 (a stage's vehicles); the detector's (detection.py):
# accused (B, N) each vehicle's set M, a bit per identity; per run alarms, false_alarms (on
# messages no attack forged), first_detected (the step of the first alarm on a forged one,
# -1), discarded (messages from an isolated identity).
Machines = namedtuple("Machines", "phase peer deadline nonce sent joiner_of done aborted rejected first_rejected top "
                                  "fault present from_peer nonce_from_peer mark mark2 accused alarms false_alarms "
                                  "first_detected discarded")
# The manoeuvres (Q,): start [step], kind (KIND_CODES), vehicle, leader, behind, lane; per
# vehicle (N,): of_vehicle (its manoeuvre, -1), middle (a join-middle joiner's vehicle to
# follow, -1), merging (a merge's rear leader), lane_order (a lane change's leader: its
# target lane, -1); timeouts [steps]; the checks (setup.Defenses); the laws' lengths.
Plan = namedtuple("Plan", "start kind vehicle leader behind lane of_vehicle middle merging lane_order reply position "
                          "join linger checks request_range gap_tolerance max_members join_distance spacing "
                          "approach_margin leave_speed_drop lanes lane_width is_linger")




def plan_of(setup) -> Plan:
    """The supervisor's constants from a Setup."""
    n, ms, dt = setup.n, setup.manoeuvres, setup.dt
    of_vehicle, middle, lane_order = np.full(n, -1, np.int64), np.full(n, -1, np.int64), np.full(n, -1, np.int64)
    merging = np.zeros(n, np.bool_)
    for q, m in enumerate(ms):
        of_vehicle[m.vehicle] = q
        if m.kind == "join-middle":
            middle[m.vehicle] = m.behind
        if m.kind == "merge":
            merging[m.vehicle] = True
        if m.kind == "lane-change":
            lane_order[m.leader] = m.lane
    steps = [int(round(getattr(setup.timeouts, name) / dt)) for name in ("reply", "position", "join", "linger")]
    column = lambda f: owned([f(m) for m in ms], np.int64)  # noqa: E731
    d, p = setup.defenses, setup.laws
    return Plan(column(lambda m: int(round(m.at / dt))), column(lambda m: KIND_CODES[m.kind]),
                column(lambda m: m.vehicle), column(lambda m: m.leader), column(lambda m: m.behind),
                column(lambda m: m.lane), of_vehicle, middle, merging, lane_order, *steps,
                bool(d is not None and d.checks), float(d.request_range), float(d.gap_tolerance),
                int(setup.max_members), float(p.join_distance), float(p.spacing), float(p.approach_margin),
                float(p.leave_speed_drop), int(setup.road.lanes), float(setup.road.lane_width),
                owned(IS_LINGER, np.bool_))


def machines(n_runs: int, n: int, n_manoeuvres: int) -> Machines:
    """Every machine idle, no outcome yet."""
    full = lambda shape, x: np.full(shape, x, np.int64)  # noqa: E731
    return Machines(full((n_runs, n), IDLE), full((n_runs, n), -1), full((n_runs, n), 0), full((n_runs, n), 0),
                    full((n_runs, n), 0), full((n_runs, n), -1), full((n_runs, n_manoeuvres), -1),
                    full((n_runs, n_manoeuvres), -1), full(n_runs, 0), full(n_runs, -1), full(n_runs, 0),
                    full(n_runs, NO_FAULT), full(n_runs, 0), full((n_runs, n), 0), full((n_runs, n), 0),
                    np.zeros((n_runs, n), np.bool_),
                    np.zeros((n_runs, n), np.bool_), full((n_runs, n), 0), full(n_runs, 0), full(n_runs, 0),
                    full(n_runs, -1), full(n_runs, 0))


@kernel
def go(s, i, phase, steps, k):
    s.phase[i] = phase
    s.deadline[i] = k + steps
    s.present[0] |= 1 << phase


@kernel
def has(s, phase):
    """A machine may be in ``phase`` (supervise's bits of the phases present)."""
    return (s.present[0] >> phase) & 1 != 0


@kernel
def go_to(s, i, phase, steps, k, peer):
    go(s, i, phase, steps, k)
    s.peer[i] = peer


@kernel
def outcome(s, plan, i, table, k):
    """The end (done or aborted: ``table``) of vehicle i's manoeuvre, if it has one and it has not ended."""
    q = plan.of_vehicle[i] if i >= 0 else -1
    if q >= 0 and s.done[q] < 0 and s.aborted[q] < 0:
        table[q] = k


@kernel
def reject(s, count, k):
    """``count`` messages refused by a check."""
    if count > 0 and s.first_rejected[0] < 0:
        s.first_rejected[0] = k
    s.rejected[0] += count


@kernel
def opened_gap(plan):
    """The gap an opener opens before GAP_READY, 2 JOIN_DISTANCE + 2 m (PLEXE joindemo) [m]."""
    return 2.0 * plan.join_distance + 2.0


@kernel
def lane_at(y, width):
    """lanes.lane_of of one lateral position: the lane its centre is in."""
    return round_half_even(y / width)


@kernel
def known(form, vehicle):
    """The formation ``vehicle`` knows: its version's (pred, lead) rows."""
    v = form.version[vehicle]
    return form.table_pred[v], form.table_lead[v]


@kernel
def newest(s, form):
    return form.table_pred[s.top[0]], form.table_lead[s.top[0]]


@kernel
def begin_commit(s, form):
    """The next version, a copy of the newest to be changed in place; -1 if the table is full."""
    v = s.top[0] + 1
    if v >= form.table_pred.shape[0]:
        s.fault[0] = TABLE_FULL
        return -1
    for j in range(form.table_pred.shape[1]):
        form.table_pred[v, j] = form.table_pred[v - 1, j]
        form.table_lead[v, j] = form.table_lead[v - 1, j]
    return v


@kernel
def end_commit(s, form, v, by):
    """Version v written (after checking it) and known by the vehicle that committed it."""
    code, _, _ = fm.formation_fault(form.table_pred[v], form.table_lead[v])
    if code != fm.FINE:
        s.fault[0] = INCONSISTENT
        return
    s.top[0] = v
    form.version[by] = v
    form.pred[by], form.lead[by] = form.table_pred[v, by], form.table_lead[v, by]


@kernel
def commit_leave(s, form, by, leaver):
    v = begin_commit(s, form)
    if v >= 0:
        fm.leave_into(form.table_pred[v], form.table_lead[v], leaver)
        end_commit(s, form, v, by)


@kernel
def link_of(d, view, i, j):
    """Link i <- j's copy (j < 0: vehicle 0's; the diagonal, which a join behind the leader
    reads in the gap check: the last link, as the numpy loop's index of -1 read it)."""
    e = d.link[i, max(j, 0)]
    return e + view.sender.shape[0] if e < 0 else e


@kernel
def beacon_position(d, view, fresh, k, dt, i, j):
    """Where i's freshest beacon of j puts j at step k (moved on by its speed over the
    age (k - generation step) dt) [m]."""
    e = link_of(d, view, i, j)
    f = view.sender[e]
    return f[POS] + f[SPD] * ((k - fresh[e]) * dt)


@kernel
def in_position(plan, ln, d, i):
    """A joiner at the back: its lane change done, in the platoon's lane, within s + 11 m of
    the last member (PLEXE); in the middle: alongside the gap, d < JOIN_DISTANCE + 1 m."""
    if d.middle_joiner[i]:
        return d.distance[i] < plan.join_distance + 1.0
    settled = ln.change[i] == NO_CHANGE or ln.change[i] == FINISHED
    return (settled and lane_at(ln.y[i], plan.lane_width) == ln.target[i]
            and d.distance[i] < plan.spacing + plan.approach_margin)


@kernel
def approach_begins(s, plan, form, ln, d, i):
    """A joiner accepted: it approaches its platoon's last member (in the middle: the
    vehicle it will follow, alongside, in its own lane), changing lane first if needed."""
    leader = plan.leader[plan.of_vehicle[i]]
    pred, lead = known(form, i)
    d.approach_leader[i] = leader
    if plan.middle[i] >= 0:
        d.approach_front[i] = plan.middle[i]
        return
    d.approach_front[i] = fm.last_member(pred, lead, leader)
    ln.target[i] = lane_at(ln.y[leader], plan.lane_width)
    if ln.target[i] != lane_at(ln.y[i], plan.lane_width):
        ln.change[i] = WAITING


@kernel
def opening_ends(d, i):
    d.opening_joiner[i] = -1
    for j in range(d.leader_override.size):
        if d.leader_override[j] == i:
            d.leader_override[j] = -1


@kernel
def aborts(plan, ln, d, i):
    """A joiner that gives up stops approaching (it drives on its own lane and speed); an
    opener stops opening; a whole-platoon lane change not begun is cancelled."""
    d.approach_front[i] = -1
    if d.opening_joiner[i] >= 0:
        opening_ends(d, i)
    if ln.platoon_change[i] and ln.change[i] == WAITING:
        ln.change[i] = NO_CHANGE
        ln.target[i] = lane_at(ln.y[i], plan.lane_width)


@part
def supervise(s, plan, form, ln, d, view, fresh, state, box, nonce_box, got, k, dt):
    """Advance one run's machines by one step (box, nonce_box (N, N): the type and nonce of
    the message delivered this step from j to i, got (N,) how many each received; ``form``,
    ``ln``, ``d``: the tick's formations, lane changes and laws' state; ``view`` and
    ``fresh``: the beacons' copies and their generation steps)."""
    n = s.phase.size
    ph, peer = s.phase, s.peer
    for i in range(n):
        p = peer[i]
        s.from_peer[i] = box[i, max(p, 0)] if p >= 0 else msg.NONE
        s.nonce_from_peer[i] = nonce_box[i, max(p, 0)]
    from_peer, nonce_from_peer = s.from_peer, s.nonce_from_peer
    # A stage moves only the machines in its phases: it is skipped where none is (the
    # phases present, a bit each, grow as machines move: go sets its phase's bit).
    present, any_got, any_new = 0, False, False
    for i in range(n):
        present |= 1 << ph[i]
        any_got = any_got or got[i] > 0
        any_new = any_new or form.new_leader[i]
    s.present[0] = present

    # Manoeuvres that start now.
    for q in range(plan.start.size):
        if plan.start[q] != k:
            continue
        kind, v = plan.kind[q], plan.vehicle[q]
        if kind == JOIN_BACK or kind == JOIN_MIDDLE or kind == MERGE:
            go_to(s, v, J_REQUEST, plan.reply, k, plan.leader[q])
            s.nonce[v] = k + 1
        elif kind == LEAVE:
            go_to(s, v, X_REQUEST, plan.reply, k, plan.leader[q])
            s.nonce[v] = k + 1
        elif kind == LANE_CHANGE:  # the leader first, each follower on its predecessor's order
            pred, lead = known(form, v)
            go_to(s, v, P_WAIT, plan.position, k, fm.follower(pred, lead, v))
            ln.target[v] = plan.lane[q]
            ln.change[v] = WAITING
            ln.platoon_change[v] = True
        else:  # split: the leader commits at once, then waits for S to confirm
            version = begin_commit(s, form)
            if version >= 0:
                fm.split_into(form.table_pred[version], form.table_lead[version], v)
                end_commit(s, form, version, plan.leader[q])
            go_to(s, plan.leader[q], L_SPLIT, plan.reply, k, v)

    # Leaders: an idle leader accepts the first request or leave it hears (a request
    # only from a sender its beacons put within range; beyond the platoon's size, REJECT).
    idle_leader = s.mark
    if any_got:
        for i in range(n):
            idle_leader[i] = ph[i] == IDLE and form.lead[i] == i
        for kind in (msg.REQUEST, msg.LEAVE):
            far = 0
            for i in range(n):
                if not idle_leader[i] or got[i] == 0:
                    continue
                first = -1
                for j in range(n):
                    if box[i, j] != kind:
                        continue
                    if kind == msg.REQUEST and plan.checks and request_residual(
                            beacon_position(d, view, fresh, k, dt, i, j), state[i, POS]) > plan.request_range:
                        far += 1
                        continue
                    if first < 0:
                        first = j
                if first < 0:
                    continue
                s.nonce[i] = nonce_box[i, first]
                idle_leader[i] = False
                if kind == msg.REQUEST and plan.max_members > 0:
                    pred, lead = newest(s, form)
                    theirs = fm.size_of(pred, lead, first) if lead[first] == first else 1
                    if fm.size_of(pred, lead, i) + theirs > plan.max_members:
                        go_to(s, i, L_REFUSING, plan.linger, k, first)
                        continue
                go_to(s, i, L_WAIT_POSITION if kind == msg.REQUEST else L_WAIT_LEFT, plan.position, k, first)
            reject(s, far, k)

    # Joiner: an ACCEPT counts only with the nonce of its own request (a replayed one does not).
    stale = 0
    if has(s, J_REQUEST):
        for i in range(n):
            if ph[i] != J_REQUEST:
                continue
            if from_peer[i] == msg.REJECT:
                outcome(s, plan, i, s.aborted, k)
                go(s, i, IDLE, 0, k)
            elif from_peer[i] == msg.ACCEPT:
                if plan.checks and nonce_residual(nonce_from_peer[i], s.nonce[i]) > 0.0:
                    stale += 1
                    continue
                go(s, i, J_APPROACH, plan.position, k)
                approach_begins(s, plan, form, ln, d, i)
    reject(s, stale, k)
    if has(s, J_APPROACH):
        for i in range(n):
            if ph[i] == J_APPROACH and in_position(plan, ln, d, i):
                # In the middle the commit waits for the gap to open: the position timeout, not T_join.
                go(s, i, J_IN_POSITION, plan.position if d.middle_joiner[i] else plan.join, k)
    if has(s, J_IN_POSITION):
        for i in range(n):
            if ph[i] == J_IN_POSITION and form.lead[i] == peer[i]:
                if d.middle_joiner[i]:  # in the formation: now into the gap
                    go(s, i, J_MERGING, plan.position, k)
                    ln.target[i] = lane_at(ln.y[form.lead[i]], plan.lane_width)
                    ln.change[i] = WAITING
                    ln.cooperative[i] = True
                    d.approach_front[i] = -1
                else:
                    go(s, i, J_DONE, plan.linger, k)
    if has(s, J_MERGING):
        for i in range(n):
            if ph[i] == J_MERGING and ln.change[i] == FINISHED:  # its lane change has finished
                go(s, i, J_DONE, plan.linger, k)

    # Leader of a join: at the back it commits; in the middle it first has the gap opened.
    if has(s, L_WAIT_POSITION):
        for i in range(n):
            if ph[i] != L_WAIT_POSITION or from_peer[i] != msg.IN_POSITION:
                continue
            joiner = peer[i]
            if plan.middle[joiner] >= 0:  # L_OPEN_GAP: OPEN_GAP to the vehicle behind the join position
                pred, lead = newest(s, form)
                s.joiner_of[i] = joiner
                go_to(s, i, L_OPEN_GAP, plan.position, k, fm.follower(pred, lead, plan.middle[joiner]))
                continue
            version = begin_commit(s, form)
            if version >= 0:
                if plan.merging[joiner]:
                    fm.merge_into(form.table_pred[version], form.table_lead[version], joiner, i)
                else:
                    fm.join_back_into(form.table_pred[version], form.table_lead[version], joiner, i)
                end_commit(s, form, version, i)
            go(s, i, L_WAIT_DONE, plan.join, k)
    # The vehicle behind the join position opens the gap, then says so.
    if any_got:
        for i in range(n):
            if ph[i] != IDLE or got[i] == 0:
                continue
            asked = -1
            for j in range(n):
                if box[i, j] == msg.OPEN_GAP:
                    asked = j
                    break
            if asked < 0:
                continue
            go_to(s, i, F_OPENING, plan.position, k, asked)
            for q in range(plan.start.size):  # its joiner: the first that is to follow its predecessor
                if plan.kind[q] == JOIN_MIDDLE and plan.behind[q] == form.pred[i]:
                    d.opening_joiner[i] = plan.vehicle[q]
                    break
            # PLEXE joindemo's temporary platoon: the vehicles behind the opener follow it as leader.
            pred, lead = known(form, i)
            behind = fm.follower_in(pred, lead, i, form.lead[i])
            while behind >= 0:
                d.leader_override[behind] = i
                behind = fm.follower_in(pred, lead, behind, form.lead[i])
    if has(s, F_OPENING):
        for i in range(n):
            if ph[i] == F_OPENING and d.pred_gap[i] > opened_gap(plan):
                go(s, i, F_READY, plan.position, k)
    if has(s, F_OPENING) or has(s, F_READY):
        for i in range(n):  # it knows the new formation: it follows its joiner
            if (ph[i] == F_OPENING or ph[i] == F_READY) and d.opening_joiner[i] >= 0 and \
                    form.pred[i] == d.opening_joiner[i]:
                opening_ends(d, i)
                go(s, i, IDLE, 0, k)
    if has(s, L_OPEN_GAP):
        for i in range(n):
            if ph[i] != L_OPEN_GAP or from_peer[i] != msg.GAP_READY:
                continue
            joiner = s.joiner_of[i]
            if plan.checks:  # believed only if the beacons of the two vehicles agree
                front = plan.middle[joiner]
                if gap_residual(beacon_position(d, view, fresh, k, dt, i, front), d.length[front],
                                beacon_position(d, view, fresh, k, dt, i, peer[i]),
                                opened_gap(plan)) > plan.gap_tolerance:
                    reject(s, 1, k)
                    continue
            version = begin_commit(s, form)
            if version >= 0:
                fm.join_middle_into(form.table_pred[version], form.table_lead[version], joiner, plan.middle[joiner])
                end_commit(s, form, version, i)
            peer[i] = joiner
            go(s, i, L_WAIT_DONE, plan.join, k)
    if has(s, L_WAIT_DONE):
        for i in range(n):
            if ph[i] == L_WAIT_DONE and from_peer[i] == msg.DONE:
                outcome(s, plan, peer[i], s.done, k)
                go(s, i, IDLE, 0, k)
            elif ph[i] == L_WAIT_DONE and from_peer[i] == msg.ABORT:  # the joiner gave up after the commit: take it out
                commit_leave(s, form, i, peer[i])

    # Leaver.
    stale = 0
    if has(s, X_REQUEST):
        for i in range(n):
            if ph[i] == X_REQUEST and from_peer[i] == msg.ACCEPT:
                if plan.checks and nonce_residual(nonce_from_peer[i], s.nonce[i]) > 0.0:
                    stale += 1
                    continue
                go(s, i, X_CHANGING, plan.position, k)
                lane = lane_at(ln.y[i], plan.lane_width)
                ln.target[i] = lane + 1 if lane + 1 < plan.lanes else lane - 1
                ln.change[i] = WAITING
    reject(s, stale, k)
    if has(s, X_CHANGING):
        for i in range(n):
            if ph[i] == X_CHANGING and ln.change[i] == FINISHED:
                go(s, i, X_LEFT, plan.position, k)
                d.cruise[i] = maximum(state[i, SPD] - plan.leave_speed_drop, 0.0)
    if has(s, X_LEFT):
        for i in range(n):
            if ph[i] == X_LEFT and form.lead[i] == -1:
                go(s, i, IDLE, 0, k)
    if has(s, L_WAIT_LEFT):
        for i in range(n):
            if ph[i] == L_WAIT_LEFT and from_peer[i] == msg.LEFT:
                commit_leave(s, form, i, peer[i])
                outcome(s, plan, peer[i], s.done, k)
                go(s, i, IDLE, 0, k)

    # Split: S confirms once it knows it leads; the leader ends on S's DONE.
    if any_new:
        for i in range(n):
            if ph[i] == IDLE and form.new_leader[i]:
                go_to(s, i, S_DONE, plan.linger, k, form.old_lead[i])
    if has(s, L_SPLIT):
        for i in range(n):
            if ph[i] == L_SPLIT and from_peer[i] == msg.DONE:
                outcome(s, plan, peer[i], s.done, k)
                go(s, i, IDLE, 0, k)

    # Whole-platoon lane change, front to back: a vehicle whose lateral move has begun
    # orders its follower (LANE_CHANGE in every beacon until its move ends); the last one
    # tells the leader (DONE), who ends the manoeuvre.
    if any_got:
        for i in range(n):
            p = form.pred[i]
            if ph[i] == IDLE and p >= 0 and box[i, p] == msg.LANE_CHANGE:
                go_to(s, i, P_WAIT, plan.position, k, form.lead[i])
                ln.target[i] = plan.lane_order[form.lead[i]]
                ln.change[i] = WAITING
                ln.platoon_change[i] = True
    if has(s, P_WAIT):
        for i in range(n):
            if ph[i] == P_WAIT and ln.platoon_change[i] and (ln.change[i] == MOVING or ln.change[i] == FINISHED):
                pred, lead = known(form, i)
                behind = fm.follower(pred, lead, i)
                if behind >= 0:
                    go_to(s, i, P_ORDER, plan.position, k, behind)
                else:
                    go_to(s, i, P_LAST, plan.position, k, form.lead[i])
    done_moving = s.mark2
    if has(s, P_ORDER) or has(s, P_LAST):
        for i in range(n):
            done_moving[i] = ln.change[i] == FINISHED
    if has(s, P_ORDER):
        for i in range(n):
            if ph[i] == P_ORDER and done_moving[i]:
                if form.lead[i] == i:  # the leader waits for the last vehicle's DONE
                    pred, lead = known(form, i)
                    go_to(s, i, L_WAIT_LANES, plan.position, k, fm.last_member(pred, lead, i))
                else:
                    go(s, i, IDLE, 0, k)
    if has(s, P_LAST):
        for i in range(n):
            if ph[i] == P_LAST and done_moving[i]:
                go(s, i, P_DONE, plan.linger, k)
    if has(s, L_WAIT_LANES):
        for i in range(n):
            if ph[i] == L_WAIT_LANES and from_peer[i] == msg.DONE:
                outcome(s, plan, i, s.done, k)
                go(s, i, IDLE, 0, k)

    # An abort heard from the peer ends a waiting machine; an expired one aborts (or,
    # lingering, simply ends).
    if any_got:
        for i in range(n):
            if from_peer[i] == msg.ABORT and not plan.is_linger[ph[i]] and ph[i] != IDLE and ph[i] != L_WAIT_DONE:
                outcome(s, plan, i, s.aborted, k)
                outcome(s, plan, peer[i], s.aborted, k)
                go(s, i, IDLE, 0, k)
    # Deadlines set this step lie ahead: only the machines that did not move can expire.
    for i in range(n):
        if k < s.deadline[i] or ph[i] == IDLE:
            continue
        if plan.is_linger[ph[i]]:
            go(s, i, IDLE, 0, k)
            continue
        if ph[i] == L_WAIT_DONE and not plan.merging[peer[i]]:  # a committed join never confirmed: take it out
            commit_leave(s, form, i, peer[i])
        outcome(s, plan, i, s.aborted, k)
        outcome(s, plan, peer[i], s.aborted, k)
        aborts(plan, ln, d, i)
        go(s, i, ABORTING, plan.linger, k)
