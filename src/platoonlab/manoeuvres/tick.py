"""The compiled tick of the manoeuvre loop (docs/manoeuvres.md, "The compiled tick").

Per step k of run b: the messages of the beacons of step k into the ring (forged ones
in place of their sender's) -> the beacons of the full graph
(network/beacon_kernels.beacon_view, the fixed platoon's own part) -> the messages they
carry, formation versions adopted -> the detector's screening of them (detection.screen)
-> the supervisor (protocol.supervise) -> lane changes -> radar and collision check
(lanes.sense) -> laws -> leader command, saturation -> record -> integrator into the
history slot of step k+1.

:func:`advance` runs a block of steps of a slice of the runs (the block of the channel's
decisions, engine/compiled/plan.BeaconPlan), or one step of it when a plant outside the
tick moves the vehicles (SUMO: loop.simulate). The supervisor's step is skipped where it
has nothing to do (no manoeuvre starts, no message is delivered, every machine idle, no
vehicle became a leader: there it changes nothing). Each formula is written once, as a
part or a kernel this module calls: the laws in control/plexe_kernels.py, the road's in
lanes.py (the collision check over lanes too, in the radar's pass over pairs:
core/collision_kernels checks one lane's neighbours), the messages' in messages.py, the
formations' in membership.py, the integrator in vehicles/plant_kernels.py.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..attacks.payload_kernels import payload_of_run
from ..attacks.schedule import attack_active
from ..control.plexe_kernels import acc_value, cacc_value, cruise_value
from ..core.history import CTL, POS, SPD
from ..core.jit import kernel, maximum, minimum, part
from ..network.beacon_kernels import beacon_view, beacons_of_run, ring_slot, view_of_run
from ..vehicles.plant_kernels import clip, lag_advance, lag_command, zoh_advance
from . import detection
from . import messages as msg
from . import protocol
from .lanes import FINISHED, MOVING, WAITING, lane_safe, lateral_at, sense

# Constants of the laws and the road (setup.Laws, lanes.Road), alpha: Rajamani eq. 7.39's gains.
Params = namedtuple("Params", "alpha spacing join_distance approach_spacing approach_extra acc_headway split_headway "
                              "split_ramp acc_lambda cc_kp cc_decel cc_accel lane_width vehicle_width change_duration "
                              "safe_standstill safe_time_gap j_approach j_in_position x_left")
# The messages: ring (B, D, N, 6) (messages.py); carries (phases,) what each phase's beacons carry;
# beacon_phase (N,): vehicle i beacons at the steps k with k % period == beacon_phase[i]
# (Beacons.sending_phase); forged messages per attack (A,);
# box, nonce_box (B, N, N), got and heard (B, N): what step k delivered (box rows of
# vehicles that got nothing are all NONE: only the others are cleared each step);
# accusations (B, N, N): the set M the freshest beacon of j delivered to i carried.
Messages = namedtuple("Messages", "ring carries beacon_phase f_sender f_to f_kind f_nonce f_window box nonce_box "
                                  "got heard accusations")
# Formations (membership.FormationTable: table_pred, table_lead (B, V, N)), each vehicle's
# version and its rows pred, lead (B, N); old_lead, new_leader, lead_since, lead_h0 (B, N).
Formations = namedtuple("Formations", "table_pred table_lead version pred lead old_lead new_leader lead_since lead_h0")
# Lane changes (B, N): lateral position y, target lane, change (NO_CHANGE ... FINISHED), its
# start y0 and t0, cooperative (h_lc = 0), platoon_change (h_lc = 0 to its own platoon);
# coop (B, N) scratch: the vehicles checked with h_lc = 0.
Lanes = namedtuple("Lanes", "y target change y0 t0 cooperative platoon_change coop")
# What the laws read (B, N) besides the beacons: link[i, j] (N, N), length (N,), middle_joiner
# (N,), the radar (lanes.sense): gap, ahead_speed, ahead; what command leaves for the
# supervisor: gap (radar), distance, pred_gap.
Drive = namedtuple("Drive", "link length cruise approach_front approach_leader opening_joiner leader_override "
                            "middle_joiner gap ahead_speed ahead distance pred_gap")
# Collisions: min_gap (B,), collisions (B,), in_contact (B, N, N); recording every `every`
# steps: states (R, B, N, 4), y, phase, pred, lead (R, B, N).
Outcome = namedtuple("Outcome", "min_gap collisions in_contact every states y phase pred lead")


@part
def outgoing(m, machines, form, k, dt, slot, i):
    """Vehicle i's message of its beacon of step k into the ring (an active attack's in
    place of its own), and the count of beacons sent carrying one (its own, as the
    protocol sends it). Only beacons carry messages: the ring's other steps are never read."""
    kind = m.carries[machines.phase[i]]
    to = -1 if kind == msg.NONE else machines.peer[i]
    nonce = machines.nonce[i]
    if kind != msg.NONE:
        machines.sent[i] += 1
    forged = 0
    for a in range(m.f_sender.size):
        if m.f_sender[a] == i and attack_active(k * dt, m.f_window, a):
            kind, to, nonce, forged = m.f_kind[a], m.f_to[a], m.f_nonce[a], 1
    msg.write(m.ring, slot, i, kind, to, form.version[i], nonce, machines.accused[i], forged)


@part
def adopt(form, heard, state, gap, split_headway, t):
    """Formation versions heard this step, some newer than their receiver's: a vehicle
    adopts the highest (its own row); one that now leads a platoon it did not lead ramps
    its time gap from the one it has (new_leader[i], cleared after the supervisor read it).
    Returns whether a vehicle became a leader."""
    became = False
    for i in range(heard.size):
        form.old_lead[i] = form.lead[i]
        if heard[i] > form.version[i]:
            v = heard[i]
            form.version[i] = v
            form.pred[i], form.lead[i] = form.table_pred[v, i], form.table_lead[v, i]
            if form.lead[i] == i and form.old_lead[i] != i:
                became = True
                form.new_leader[i] = True
                form.lead_since[i] = t
                h0 = (gap[i] - 2.0) / maximum(state[i, SPD], 0.1)
                form.lead_h0[i] = minimum(maximum(h0, 0.0), split_headway)
    return became


@part
def exchange(m, machines, form, payload, beacons, view, ends, hist, k, k0, slot, dt, split_headway, gap):
    """Step k's messages sent, beacons delivered, versions adopted (one run); whether the
    supervisor has something to do in this run."""
    n = form.version.size
    sending = beacons.sending_phase[k - k0]
    for i in range(n):
        if m.beacon_phase[i] == sending:
            outgoing(m, machines, form, k, dt, slot, i)
    # The ages are not kept: what reads one takes it from the generation step (beacon_position).
    beacon_view(beacons, payload, ends, hist, k, k0, slot, dt, view, False, False, True)
    for i in range(n):
        m.heard[i] = -1
        if m.got[i] > 0:
            m.got[i] = 0
            for j in range(n):
                m.box[i, j] = msg.NONE
                m.nonce_box[i, j] = 0
    depth = hist.shape[0]
    busy = newer = False
    for q in range(view.n_changed[0]):
        e = view.changed[q]
        receiver = ends.receiver[e]
        if msg.receive(m.ring, ring_slot(beacons.fresh[e], k, slot, depth), ends.sender[e], receiver, m.box,
                       m.nonce_box, m.got, m.heard, m.accusations):
            busy = True
        newer = newer or m.heard[receiver] > form.version[receiver]
    view.n_changed[0] = 0
    if newer and adopt(form, m.heard, hist[slot], gap, split_headway, k * dt):
        busy = True
    for i in range(n):
        busy = busy or machines.phase[i] != protocol.IDLE
    return busy


@part
def lanes(ln, form, p, length, state, t):
    """Start the lane changes whose target lane is safe (eq. 4); move the others along eq. (1)."""
    n = ln.y.size
    position, speed = state[:, POS], state[:, SPD]
    for i in range(n):
        if ln.change[i] != WAITING:
            continue
        whole = ln.platoon_change[i]
        for j in range(n):  # a whole platoon's change: h_lc = 0 to its own platoon only
            ln.coop[j] = whole and form.lead[j] == form.lead[i]
        # A joiner into a gap its platoon opened for it: no time gap to anyone.
        h = 0.0 if ln.cooperative[i] and not whole else p.safe_time_gap
        if lane_safe(i, ln.target[i], position, speed, ln.y, length, p.lane_width, p.vehicle_width,
                     p.safe_standstill, h, p.change_duration, ln.coop):
            ln.change[i] = MOVING
            ln.t0[i] = t
            ln.y0[i] = ln.y[i]
    for i in range(n):
        if ln.change[i] == MOVING:
            ln.y[i] = lateral_at(ln.y0[i], ln.target[i] * p.lane_width, ln.t0[i], p.change_duration, t)
            if t >= ln.t0[i] + p.change_duration:
                ln.change[i] = FINISHED


@part
def beacon_distance(d, view, fresh, k, dt, state, i, j):
    """Bumper distance from i to vehicle j by i's beacon of j, moved on by its speed over the age [m]."""
    return protocol.beacon_position(d, view, fresh, k, dt, i, j) - d.length[max(j, 0)] - state[i, POS]


@part
def cacc_to(p, d, view, state, i, spacing, gap, front, leader):
    """Rajamani eq. 7.39 for vehicle i with the beacons of ``front`` and ``leader``."""
    f = view.sender[protocol.link_of(d, view, i, front)]
    ld = view.sender[protocol.link_of(d, view, i, leader)]
    return cacc_value(p.alpha, f[CTL], ld[CTL], f[SPD], ld[SPD], state[i, SPD], spacing, gap)


@part
def command(p, d, form, ln, phase, view, fresh, k, dt, state, t, u):
    """Each vehicle's law, selected by its role (docs/manoeuvres.md, "Laws"): CACC to its
    predecessor, the opener's faked CACC to its joiner, the joiner's approach, ACC for a
    leader and for a vehicle outside any platoon."""
    position, speed = state[:, POS], state[:, SPD]
    for i in range(u.size):
        v = speed[i]
        gap_r, v_ahead, seen = d.gap[i], d.ahead_speed[i], d.ahead[i]
        pred = form.pred[i]
        # The radar's gap where it sees the predecessor; else (it is in another lane, or
        # someone is between) the distance from the predecessor's beacon.
        member_gap = gap_r if seen == pred else beacon_distance(d, view, fresh, k, dt, state, i, pred)
        d.pred_gap[i] = member_gap if pred >= 0 else np.inf
        leader = d.leader_override[i] if d.leader_override[i] >= 0 else form.lead[i]
        front = d.approach_front[i]
        d.distance[i] = beacon_distance(d, view, fresh, k, dt, state, i, front) if front >= 0 else np.inf
        approaching = phase[i] == p.j_approach or phase[i] == p.j_in_position
        is_member = pred >= 0 and phase[i] != p.x_left
        u_cc = cruise_value(v, d.cruise[i], p.cc_kp, p.cc_decel, p.cc_accel)
        if approaching and not is_member:  # PLEXE's faked CACC, capped by the approach's cruise speed
            head = view.sender[protocol.link_of(d, view, i, d.approach_leader[i])]
            spacing = p.join_distance if d.middle_joiner[i] else p.approach_spacing
            u[i] = minimum(cacc_to(p, d, view, state, i, spacing, d.distance[i], front, d.approach_leader[i]),
                           cruise_value(v, head[SPD] + p.approach_extra, p.cc_kp, p.cc_decel, p.cc_accel))
        elif form.lead[i] == i:  # a leader: ACC at its (ramping) time gap
            if i == 0:
                h = p.acc_headway
            else:
                ramp = minimum(maximum((t - form.lead_since[i]) / p.split_ramp, 0.0), 1.0)
                h = form.lead_h0[i] + (p.split_headway - form.lead_h0[i]) * ramp
            h = maximum(h, 0.05)
            u[i] = acc_value(v, v_ahead, gap_r, h, h, p.acc_lambda, u_cc)
        elif is_member:
            joiner = d.opening_joiner[i]
            if joiner >= 0:  # PLEXE joindemo: the opener follows the joiner at JOIN_DISTANCE
                gap = beacon_distance(d, view, fresh, k, dt, state, i, joiner)
                u[i] = cacc_to(p, d, view, state, i, p.join_distance, gap, joiner, leader)
            else:
                u[i] = cacc_to(p, d, view, state, i, p.spacing, member_gap, pred, leader)
        else:
            u[i] = acc_value(v, v_ahead, gap_r, p.acc_headway, p.acc_headway, p.acc_lambda, u_cc)


@part
def record(out, b, row, state, u, y, phase, form):
    for i in range(u.size):
        for f in range(CTL):
            out.states[row, b, i, f] = state[i, f]
        out.states[row, b, i, CTL] = u[i]
        out.y[row, b, i] = y[i]
        out.phase[row, b, i] = phase[i]
        out.pred[row, b, i] = form.pred[i]
        out.lead[row, b, i] = form.lead[i]


@kernel
def advance(first_run, last_run, k0, k_first, k1, n_steps, dt, history, ends, view, beacons, payload, messages,
            machines, plan, formations, lane_changes, drive, params, leader_u, leader_gain, plant, zoh, lag, steered,
            given_y, raw_u, u, outcome):
    """Steps [k_first, k1) of runs [first_run, last_run), in the block of the channel's
    decisions that starts at step k0. The integrator is one of ``zoh`` and ``lag``, the
    other None (Numba compiles only the one given). ``raw_u`` (B, N) receives the laws'
    commands before the vehicle's command path (what a plant outside, SUMO, is fed);
    ``steered``: that plant's lateral positions at step k_first, ``given_y`` (B, N),
    replace the tick's own once its lane changes are decided (a flag, not None, so that
    SUMO's runs and their native reference on SUMO's update share one specialization)."""
    depth = history.shape[1]
    every = outcome.every
    for b in range(first_run, last_run):
        hist, form, ln, d = history[b], _form(formations, b), _lanes(lane_changes, b), _drive(drive, b)
        m, s, v = _messages(messages, b), _machines(machines, b), view_of_run(view, b)
        beacons_b, payload_b, u_b = beacons_of_run(beacons, b), payload_of_run(payload, b), u[b]
        slot = k_first % depth
        row = -(-k_first // every)  # the next recording row, and its step
        next_record = row * every
        for k in range(k_first, k1):
            following = slot + 1 if slot + 1 < depth else 0
            state = hist[slot]
            t = k * dt
            busy = exchange(m, s, form, payload_b, beacons_b, v, ends, hist, k, k0, slot, dt, params.split_headway,
                            d.gap)
            for q in range(plan.start.size):
                busy = busy or plan.start[q] == k
            if busy:
                detection.screen(s, plan, form, d, v, beacons_b.fresh, state, m.ring, m.box, m.nonce_box, m.got,
                                 m.accusations, k, dt)
                protocol.supervise(s, plan, form, ln, d, v, beacons_b.fresh, state, m.box, m.nonce_box, m.got, k, dt)
                for i in range(u_b.size):  # read (adopt's new leaders of this step)
                    form.new_leader[i] = False
            lanes(ln, form, params, d.length, state, t)
            if steered:  # the plant's lateral positions, read by the radar, overlap and record
                for i in range(u_b.size):
                    ln.y[i] = given_y[b, i]
            # The radar and the collision check: the state and lateral positions the laws see.
            smallest, onsets = sense(state[:, POS], state[:, SPD], ln.y, d.length, params.vehicle_width, d.gap,
                                     d.ahead_speed, d.ahead, outcome.in_contact[b])
            if smallest < outcome.min_gap[b]:
                outcome.min_gap[b] = smallest
            outcome.collisions[b] += onsets
            command(params, d, form, ln, s.phase, v, beacons_b.fresh, k, dt, state, t, u_b)
            u_b[0] = leader_u[k] - leader_gain * state[0, SPD]
            for i in range(u_b.size):
                raw_u[b, i] = u_b[i]
            if lag is None:
                clip(plant, u_b)
            else:
                lag_command(plant, lag, state, u_b)
            if k == next_record:
                record(outcome, b, row, state, u_b, ln.y, s.phase, form)
                row += 1
                next_record += every
            if k < n_steps:
                if zoh is not None:
                    zoh_advance(plant, zoh, state, 0, u_b, hist[following])
                if lag is not None:
                    lag_advance(plant, lag, state, 0, u_b, hist[following])
            slot = following


@kernel
def _messages(m, b):
    return Messages(m.ring[b], m.carries, m.beacon_phase, m.f_sender, m.f_to, m.f_kind, m.f_nonce, m.f_window,
                    m.box[b], m.nonce_box[b], m.got[b], m.heard[b], m.accusations[b])


@kernel
def _machines(s, b):
    return protocol.Machines(s.phase[b], s.peer[b], s.deadline[b], s.nonce[b], s.sent[b], s.joiner_of[b], s.done[b],
                             s.aborted[b], s.rejected[b:b + 1], s.first_rejected[b:b + 1], s.top[b:b + 1],
                             s.fault[b:b + 1], s.present[b:b + 1], s.from_peer[b], s.nonce_from_peer[b], s.mark[b],
                             s.mark2[b], s.accused[b], s.alarms[b:b + 1], s.false_alarms[b:b + 1],
                             s.first_detected[b:b + 1], s.discarded[b:b + 1])


@kernel
def _form(f, b):
    return Formations(f.table_pred[b], f.table_lead[b], f.version[b], f.pred[b], f.lead[b], f.old_lead[b],
                      f.new_leader[b], f.lead_since[b], f.lead_h0[b])


@kernel
def _lanes(ln, b):
    return Lanes(ln.y[b], ln.target[b], ln.change[b], ln.y0[b], ln.t0[b], ln.cooperative[b], ln.platoon_change[b],
                 ln.coop[b])


@kernel
def _drive(d, b):
    return Drive(d.link, d.length, d.cruise[b], d.approach_front[b], d.approach_leader[b], d.opening_joiner[b],
                 d.leader_override[b], d.middle_joiner, d.gap[b], d.ahead_speed[b], d.ahead[b], d.distance[b],
                 d.pred_gap[b])
