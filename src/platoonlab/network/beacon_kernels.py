"""Beacon delivery into the link view, written once: the compiled tick runs these parts
one run at a time (engine/compiled/loop.py), the loops that step every run together (the
numpy loop, the junction crossing: engine/beacon_network.py) through :func:`deliver_runs`.

A link's information is the freshest beacon delivered by step k: arrivals wait at the
history slot of their arrival step, and where a link's freshest generation step rises the
sender's (and the receiver's own) state of that step is copied out of the history, and the
payload attacks act on the copy (attacks/payload_kernels.py).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..attacks.payload_kernels import corrupt_copy, payload_of_run
from ..core.kernels import kernel, part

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
# distance (B, E): each link's distance at this step where the vehicles are not on one line
# (the junction's roads: set by the caller before the step); (B, 0): |x_j - x_i|.
Beacons = namedtuple("Beacons", "phase_start phase_links sending_phase beacon_index decisions pending queue "
                                "queue_count fresh radio_u pdr pdr_inv_step sent delivered distance_sum distance")
# What the delivery keeps from step to step, every run: the fields of Beacons that are not
# the block's plan (engine/compiled/plan.BeaconPlan.beacons puts the two together).
class Delivery(namedtuple("Delivery", "pending queue queue_count fresh sent delivered distance_sum distance")):
    __slots__ = ()

    @property
    def counts(self) -> tuple:
        """(sent, delivered, distance_sum) per run and link: what the channel did."""
        return self.sent, self.delivered, self.distance_sum


def delivery_arrays(n_runs: int, n_links: int, depth: int, distances: bool = False) -> Delivery:
    """Nothing pending, every link's information from step 0, no beacon counted; ``distances``:
    room for the caller's per-link distances (vehicles not on one road), else (B, 0)."""
    B, E = n_runs, n_links
    return Delivery(np.full((B, E, depth), -1, np.int64), np.zeros((B, depth, E), np.uint64),
                    np.zeros((B, depth), np.int64), np.zeros((B, E), np.int64), np.zeros((B, E), np.int64),
                    np.zeros((B, E), np.int64), np.zeros((B, E)), np.zeros((B, E) if distances else (B, 0)))


@kernel
def view_of_run(view, b):
    return View(view.sender[b], view.own[b], view.age[b], view.changed[b], view.n_changed[b])


@kernel
def beacons_of_run(beacons, b):
    return Beacons(beacons.phase_start, beacons.phase_links, beacons.sending_phase, beacons.beacon_index,
                   beacons.decisions[b], beacons.pending[b], beacons.queue[b], beacons.queue_count[b],
                   beacons.fresh[b], beacons.radio_u[b], beacons.pdr, beacons.pdr_inv_step, beacons.sent[b],
                   beacons.delivered[b], beacons.distance_sum[b], beacons.distance[b])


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
            if beacons.distance.size:
                d = beacons.distance[e]
            else:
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


@part
def queue_arrivals(beacons, slot_k):
    """The links with an arrival at the step of history slot ``slot_k`` that a medium wrote
    into ``pending`` itself (the frame level, the sidelink's event level) join the slot's
    queue, in link order, for beacon_view to deliver."""
    for e in range(beacons.pending.shape[0]):
        if beacons.pending[e, slot_k] >= 0:
            q = beacons.queue_count[slot_k]
            beacons.queue[slot_k, q] = np.uint64(e)
            beacons.queue_count[slot_k] = q + 1


@kernel
def deliver_runs(beacons, payload, ends, buffer, k, k0, slot_k, dt, sender, own, scratch, from_medium):
    """beacon_view at step k for every run of a loop that holds runs second: the history
    ``buffer`` (depth, B, N, F), the view's copies ``sender``, ``own`` (F, B, E); the view's
    ages come from ``beacons.fresh`` where read (network/view.BeaconView). ``scratch``: a
    View of (B, 1) arrays the delivery needs no more of (no ages, no changed list)."""
    for b in range(buffer.shape[1]):
        beacons_b = beacons_of_run(beacons, b)
        if from_medium:
            queue_arrivals(beacons_b, slot_k)
        view = View(sender[:, b, :].T, own[:, b, :].T, scratch.age[b], scratch.changed[b], scratch.n_changed[b])
        beacon_view(beacons_b, payload_of_run(payload, b), ends, buffer[:, b], k, k0, slot_k, dt, view, False, True,
                    False)
