"""The collaborative detector of forged manoeuvre messages (docs/manoeuvres.md, "Detecting
forged manoeuvre messages"), in the structure of seed Algorithm 1 (docs/attacks.md).

Each vehicle i screens what is delivered to it before its supervisor sees it:

- a message from an identity in its set M_i is discarded (isolation);
- any other gets its residual (residuals.py: a REQUEST's range, a GAP_READY's gap, an
  answer's nonce) against i's own information; one over its threshold is an **alarm**;
- an alarm **accuses** the sender's identity (it joins M_i) unless i depends on that
  identity (a member of its platoon, its manoeuvre's peer, its manoeuvre's leader): a
  forgery under one of those identities is only flagged, since isolating the honest
  vehicle it impersonates would cut the platoon or the manoeuvre apart;
- every beacon carries its sender's M (messages.ACCUSED): a vehicle adopts what its
  leader's freshest beacon carries, except the identities it depends on.

The message the alarm was raised on still reaches the supervisor, whose check refuses it
as before; isolation begins with the sender's next message. M only grows during a run.
Identities 63 and beyond have no bit: they can raise alarms, never be isolated.
"""

from __future__ import annotations

import numpy as np

from ..core.history import POS
from ..core.kernels import kernel, part
from . import messages as msg
from .protocol import IDLE, beacon_position, known, link_of, opened_gap
from .residuals import gap_residual, nonce_residual, request_residual

BITS = 63  # identities with a bit in an int64 set


@kernel
def bit(j):
    """Identity j's bit in a set M (none beyond BITS)."""
    return 1 << j if 0 <= j < BITS else 0


@kernel
def holds(accused, j):
    return accused & bit(j) != 0


@kernel
def depends_on(s, plan, form, i, j):
    """Whether i needs identity j's messages: itself, a vehicle of its platoon (the
    formation i knows), the peer of its manoeuvre under way, the leader its manoeuvre is with."""
    if j == i or (s.phase[i] != IDLE and s.peer[i] == j):
        return True
    q = plan.of_vehicle[i]
    if q >= 0 and plan.leader[q] == j:
        return True
    _, lead = known(form, i)
    return lead[i] >= 0 and lead[j] == lead[i]


@kernel
def adopt_from_leader(s, plan, form, accusations, i):
    """i takes the accusations its leader's freshest beacon carried, but none of an identity it depends on."""
    leader = form.lead[i]
    if leader < 0 or leader == i:
        return
    new = accusations[i, leader] & ~s.accused[i]
    if new == 0:
        return
    for j in range(s.accused.size):
        if new & bit(j) != 0 and not depends_on(s, plan, form, i, j):
            s.accused[i] |= bit(j)


@kernel
def seen_position(d, view, fresh, k, dt, state, i, j):
    """Where i knows vehicle j now [m]: by its radar if its last reading (lanes.sense, a
    step old: the tick's radar runs after the supervisor) saw j, else by its beacon of j
    moved on by the age."""
    if d.ahead[i] == j:
        return state[i, POS] + d.gap[i] + d.length[j]
    return beacon_position(d, view, fresh, k, dt, i, j)


@kernel
def gap_ready_excess(s, plan, form, d, view, fresh, k, dt, state, i, j):
    """Eq. (7) less its threshold for a GAP_READY from j to i: the gap claimed open ahead of
    j is the one before the vehicle i's join in the middle is to follow (or, with no such
    join, before j's predecessor as i knows the formation); none there: implausible."""
    joiner = s.joiner_of[i]
    if joiner >= 0:
        front = plan.middle[joiner]
    else:
        pred, _ = known(form, i)
        front = pred[j]
    if front < 0:
        return np.inf
    return gap_residual(seen_position(d, view, fresh, k, dt, state, i, front), d.length[front],
                        seen_position(d, view, fresh, k, dt, state, i, j), opened_gap(plan)) - plan.gap_tolerance


@kernel
def excess(s, plan, form, d, view, fresh, k, dt, state, nonce_box, kind, i, j):
    """How far the residual of j's message to i (of type ``kind``) exceeds its threshold
    (> 0: an alarm); -inf for a message with no residual."""
    if kind == msg.REQUEST:
        return request_residual(beacon_position(d, view, fresh, k, dt, i, j), state[i, POS]) - plan.request_range
    if kind == msg.GAP_READY:
        return gap_ready_excess(s, plan, form, d, view, fresh, k, dt, state, i, j)
    if kind == msg.ACCEPT and s.nonce[i] > 0:  # one to a vehicle that never requested moves nothing
        return nonce_residual(nonce_box[i, j], s.nonce[i])
    return -np.inf


@kernel
def alarm(s, plan, form, forged, i, j, k):
    """An alarm raised by i on j's message (``forged``: the ground truth, for the scores only)."""
    s.alarms[0] += 1
    if not forged:
        s.false_alarms[0] += 1
    elif s.first_detected[0] < 0:
        s.first_detected[0] = k
    if not depends_on(s, plan, form, i, j):
        s.accused[i] |= bit(j)


@part
def screen(s, plan, form, d, view, fresh, state, ring, box, nonce_box, got, accusations, k, dt):
    """One run's step of the detector, before the supervisor (protocol.supervise) reads
    ``box``: the leaders' accusations adopted, isolated senders' messages discarded (their
    box entries NONE), the others' residuals checked."""
    if not plan.checks:
        return
    depth = ring.shape[0]
    n = s.accused.size
    # Accusations come only from alarms: before this run's first, every beacon's set is empty.
    adopting = s.alarms[0] > 0
    for i in range(n):
        if adopting:
            adopt_from_leader(s, plan, form, accusations, i)
        if got[i] == 0:
            continue
        for j in range(n):
            kind = box[i, j]
            if kind == msg.NONE:
                continue
            if holds(s.accused[i], j):
                box[i, j] = msg.NONE
                s.discarded[0] += 1
                continue
            if excess(s, plan, form, d, view, fresh, k, dt, state, nonce_box, kind, i, j) > 0.0:
                forged = ring[fresh[link_of(d, view, i, j)] % depth, j, msg.FORGED] != 0
                alarm(s, plan, form, forged, i, j, k)
