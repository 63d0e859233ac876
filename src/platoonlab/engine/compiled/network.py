"""Kernels of the information model: the link view of one run at step k.

Mirrors :mod:`platoonlab.network.beacons` and :mod:`platoonlab.network.prescribed` (the
numpy reference); the payload attacks are :mod:`platoonlab.attacks.payload_kernels`'s. Everything random (loss and
latency of each beacon, channel attacks, random-walk delays, falsification noise) is
drawn by numpy beforehand (:mod:`.plan`); these kernels do the deterministic part.

Arrays hold every run, run first; ``*_of_run`` take one run's slices, which the parts
of the tick work on (fields last: the view is (E, 4) per run).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from numba.extending import overload

from ...attacks.payload_kernels import corrupt_copy
from ...core.jit import kernel, maximum, minimum, part
from ...core.jitable import compiled
from ...network.cv2x.platoon import platoon_step as sidelink_platoon_step
from ...network.delay_kernels import delayed_point
from ...network.radio.frame import platoon_step

# The frame level's step (network/radio/frame.py) and the sidelink event level's
# (network/cv2x/platoon.py): the numpy engine's entry points themselves, so the two engines
# share one compilation and one cache entry of each medium.
frame_step = compiled(platoon_step, True)
sidelink_step = compiled(sidelink_platoon_step, True)

FIELD_COUNT = 4  # position, speed, acceleration, control (core.history.FIELDS)

# changed[b, :n_changed[b, 0]]: the links whose copy was replaced since the controller last
# ran (the tick empties the list after it; the adaptive law recomputes its errors for
# them alone, every other part reads the copies every step). At most 2E: the start
# lists every link, and step 0 may add each again. ``own`` is kept up to date for the
# adaptive law and the controller components that read it (own_copies), ``changed`` for
# the adaptive law alone (changed_list): no other law reads them.
# Arrays of link indices (changed, Beacons.phase_links and queue) are unsigned: a link
# indexes a dozen arrays in a step, and a signed index costs three more instructions
# at each (the test for a negative, Python-style index).
View = namedtuple("View", "sender own age changed n_changed")  # (B, E, 4) x2, (B, E) [s], (B, 2E), (B, 1)
# decisions[b, j, e]: delay [steps] of link e's j-th beacon of the block (the one generated
# at k0 + phase[e] + j * period, k0 the block's first step), or -1 if lost; at step k the
# links with phase[e] == sending_phase[k - k0] send their beacon_index[k - k0]-th beacon.
# The links of phase p are phase_links[phase_start[p]:phase_start[p + 1]], in link order.
# pending[b, e, s]: newest generation step arriving at the step held in history slot s
# (-1: none); queue[b, s, :queue_count[b, s]] the links with such an arrival, so that a step
# visits only the links that send or receive (their ages are computed only where read:
# ``need_age``). The queue is kept in link order only under payload attacks, whose noisy
# falsification draws its normals in that order; without them links are independent
# and the order of their deliveries cannot change a number.
# 802.11p (analytical): a sent beacon is delivered when radio_u[b, j, e] < PDR(d), d the
# distance at generation, read from the table ``pdr`` (spacing 1 / pdr_inv_step); sent,
# delivered and distance_sum (B, E) count what the channel did. pdr.size == 0: no radio.
Beacons = namedtuple("Beacons", "phase_start phase_links sending_phase beacon_index decisions pending queue "
                                "queue_count fresh radio_u pdr pdr_inv_step sent delivered distance_sum")
# 802.11p at the frame level, one run: the medium's arrays (network/radio/medium.State),
# its radio (Phy), the run's numpy Generator, the platoon's and the run's arrays
# (network/radio/frame.Platoon, Run); fault[0]: the medium's last fault (0: none).
FrameRun = namedtuple("FrameRun", "state phy rng platoon run fault")
# The C-V2X sidelink at the event level, one run: its kernel.State, kernel.Params, the run's
# numpy Generator, the platoon's and the run's arrays (network/cv2x/platoon.Platoon, Run).
SidelinkRun = namedtuple("SidelinkRun", "state params rng platoon run fault")
# shift >= 0: every link delayed by exactly ``shift`` steps (a copy from history);
# otherwise tau = table[k, e] (table[0, e] if it has one row: constant delays), or the
# random walk walk[b, walk_column[e]] where >= 0, moved at step k by the uniforms
# walk_draws[b, k - k0].
Prescribed = namedtuple("Prescribed", "shift table walk_column walk walk_step walk_bound walk_draws")
@kernel
def view_of_run(view, b):
    return View(view.sender[b], view.own[b], view.age[b], view.changed[b], view.n_changed[b])


@kernel
def beacons_of_run(beacons, b):
    return Beacons(beacons.phase_start, beacons.phase_links, beacons.sending_phase, beacons.beacon_index,
                   beacons.decisions[b], beacons.pending[b], beacons.queue[b], beacons.queue_count[b],
                   beacons.fresh[b], beacons.radio_u[b], beacons.pdr, beacons.pdr_inv_step, beacons.sent[b],
                   beacons.delivered[b], beacons.distance_sum[b])


@kernel
def pdr_at(table, inv_step, d):
    """PdrTable.at (network/radio/analytical.py) for one distance d [m], operation for operation."""
    x = d * inv_step
    last = table.size - 1
    if not x < last:  # beyond the table, or nan
        return 0.0
    low = np.floor(x)
    i = int(low)
    frac = x - low
    a = table[i]
    c = table[min(i + 1, last)]
    return a + frac * (c - a)


@kernel
def prescribed_of_run(pres, b):
    return Prescribed(pres.shift, pres.table, pres.walk_column, pres.walk[b], pres.walk_step, pres.walk_bound,
                      pres.walk_draws[b])


@kernel
def ring_slot(step, k, slot_k, depth):
    """History slot of ``step`` (k - depth < step <= k) when step k is in slot_k: the ring
    index without an integer division (one per link and step would cost more than the
    rest of the tick)."""
    slot = slot_k - (k - step)
    if slot < 0:
        slot += depth
        if slot < 0:  # older than the ring: where step % depth points, as numpy reads it
            slot %= depth
    return slot


@part
def mark_changed(view, e):
    n = view.n_changed[0]
    view.changed[n] = e
    view.n_changed[0] = n + 1


@part
def copy_link(history, ends, e, src, view, own_copies, changed_list):
    """Link e's copy of the sender's state held in history slot ``src``; with
    ``own_copies`` also the receiver's own state of that step, with ``changed_list`` e in
    the changed links. (Rows are taken once: indexed in the loop, the vehicle's index was
    loaded again for every field, as a store to the copy might have changed it.)"""
    state, copy = history[src, ends.sender[e]], view.sender[e]
    for f in range(FIELD_COUNT):
        copy[f] = state[f]
    if own_copies:
        state, copy = history[src, ends.receiver[e]], view.own[e]
        for f in range(FIELD_COUNT):
            copy[f] = state[f]
    if changed_list:
        mark_changed(view, e)


@part
def corrupt(payload, history, ends, e, gen, t_gen, view):
    """The payload attacks on link e's copy, generated at step ``gen`` (a float in
    prescribed mode) at t_gen [s] (attacks/payload_kernels.py)."""
    corrupt_copy(payload, history[:, ends.sender[e]], view.sender[e], e, gen, t_gen)


@part
def beacon_view(beacons, payload, ends, history, k, k0, slot_k, dt, view, need_age, own_copies, changed_list):
    """BeaconNetwork.step: send the beacons of step k, deliver those arriving at k; where a
    link's freshest generation step rises, copy sender's and receiver's states of that step.

    Arrivals wait in ``pending`` at the history slot of their arrival step (a delay is at
    most depth - 1 steps). Links are independent, so sending every beacon of the step
    before delivering gives the reference's per-link order; under payload attacks the
    deliveries go in link order (a noisy falsification draws its normals in that order).
    Sorting the queue costs a third of a 1000-vehicle run, so it is skipped without them.
    The receiver's own copy and the list of changed links are kept only for the laws that
    read them (``own_copies``, ``changed_list``: see View)."""
    depth = history.shape[0]
    pending, fresh, queue, queue_count = beacons.pending, beacons.fresh, beacons.queue, beacons.queue_count
    sending = beacons.sending_phase[k - k0]
    j = beacons.beacon_index[k - k0]
    radio = beacons.pdr.size > 0
    in_link_order = payload.kind.size > 0
    for p in range(beacons.phase_start[sending], beacons.phase_start[sending + 1]):
        e = beacons.phase_links[p]
        delay = beacons.decisions[j, e]
        if radio:
            d = abs(history[slot_k, ends.sender[e], 0] - history[slot_k, ends.receiver[e], 0])
            beacons.sent[e] += 1
            beacons.distance_sum[e] += d
            if delay >= 0 and not beacons.radio_u[j, e] < pdr_at(beacons.pdr, beacons.pdr_inv_step, d):
                delay = -1
            if delay >= 0:
                beacons.delivered[e] += 1
        if delay >= 0:
            slot = slot_k + delay
            slot = slot - depth if slot >= depth else slot
            waiting = pending[e, slot]
            if waiting < 0:  # the link joins the slot's queue
                q = queue_count[slot]
                while in_link_order and q > 0 and queue[slot, q - 1] > e:
                    queue[slot, q] = queue[slot, q - 1]
                    q -= 1
                queue[slot, q] = e
                queue_count[slot] += 1
            if waiting < k:
                pending[e, slot] = k
    for q in range(queue_count[slot_k]):
        e = queue[slot_k, q]
        arrived = pending[e, slot_k]
        pending[e, slot_k] = -1
        if arrived > fresh[e]:
            fresh[e] = arrived
            src = ring_slot(arrived, k, slot_k, depth)
            copy_link(history, ends, e, src, view, own_copies, changed_list)
            if payload.kind.size:
                corrupt(payload, history, ends, e, float(arrived), arrived * dt, view)
    queue_count[slot_k] = 0
    if need_age:
        for e in range(ends.sender.size):
            view.age[e] = (k - fresh[e]) * dt


def medium_step(medium, k, position, pending):
    """Step k of one run's medium, chosen by its class (as Python: NUMBA_DISABLE_JIT); 0 or a fault."""
    if isinstance(medium, SidelinkRun):
        sidelink_step(medium.state, medium.params, medium.rng, medium.platoon, medium.run, k, position, pending)
        return 0
    return frame_step(medium.state, medium.phy, medium.rng, medium.platoon, medium.run, k, position, pending)


@overload(medium_step)
def _medium_step(medium, k, position, pending):
    """medium_step compiled: the class of the medium's tuple picks the step at compile time."""
    if medium.instance_class is SidelinkRun:
        def impl(medium, k, position, pending):
            sidelink_step(medium.state, medium.params, medium.rng, medium.platoon, medium.run, k, position, pending)
            return 0
        return impl

    def impl(medium, k, position, pending):
        return frame_step(medium.state, medium.phy, medium.rng, medium.platoon, medium.run, k, position, pending)
    return impl


@part
def frame_beacons(medium, beacons, state, k, slot_k):
    """The medium's step k (802.11p's frame level, the sidelink's event level): it takes the
    beacons of step k (the positions of ``state``) and runs to t_{k+1}, writing its arrivals
    into ``pending`` (network/radio/frame.platoon_step, network/cv2x/platoon.platoon_step, as
    the numpy engine does); the links with an arrival at step k then join the slot's queue,
    in link order, for beacon_view to deliver."""
    status = medium_step(medium, k, state[:, 0], beacons.pending)
    if status != 0:
        medium.fault[0] = status
    for e in range(beacons.pending.shape[0]):
        if beacons.pending[e, slot_k] >= 0:
            q = beacons.queue_count[slot_k]
            beacons.queue[slot_k, q] = np.uint64(e)
            beacons.queue_count[slot_k] = q + 1


@part
def prescribed_view(pres, payload, ends, history, k, k0, slot_k, dt, view, own_copies, changed_list, copies):
    """PrescribedDelays.step: states at t - tau_ij(t), linearly interpolated in history
    (the receiver's own copy and the changed links only where read, as in beacon_view). A constant delay's ages are constant, set once at step 0; without
    ``copies`` the controller reads the history's row itself (plexe.command)."""
    depth = history.shape[0]
    n_links = ends.sender.size
    if pres.shift >= 0:
        if k == 0:
            for e in range(n_links):
                view.age[e] = pres.shift * dt
        if copies:
            src = ring_slot(max(k - pres.shift, 0), k, slot_k, depth)
            for e in range(n_links):
                copy_link(history, ends, e, src, view, own_copies, changed_list)
    else:
        if k > 0:
            for w in range(pres.walk.size):
                moved = pres.walk[w] + pres.walk_step[w] * (2 * pres.walk_draws[k - k0, w] - 1)
                pres.walk[w] = minimum(maximum(moved, 0.0), pres.walk_bound[w])
        row = k if pres.table.shape[0] > 1 else 0
        for e in range(n_links):
            column = pres.walk_column[e]
            tau = pres.table[row, e] if column < 0 else pres.walk[column]
            lo, hi, frac = delayed_point(k, tau, dt)
            s_lo = ring_slot(max(lo, 0), k, slot_k, depth)
            s_hi = ring_slot(max(hi, 0), k, slot_k, depth)
            for f in range(FIELD_COUNT):
                a, c = history[s_lo, ends.sender[e], f], history[s_hi, ends.sender[e], f]
                view.sender[e, f] = a + frac * (c - a)
            if own_copies:
                for f in range(FIELD_COUNT):
                    a, c = history[s_lo, ends.receiver[e], f], history[s_hi, ends.receiver[e], f]
                    view.own[e, f] = a + frac * (c - a)
            if changed_list:
                mark_changed(view, e)
            view.age[e] = tau
    if payload.kind.size:
        for e in range(n_links):
            gen = k - view.age[e] / dt
            corrupt(payload, history, ends, e, gen, gen * dt, view)
