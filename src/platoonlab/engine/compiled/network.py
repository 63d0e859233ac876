"""Kernels of the information model around the beacon delivery (which is
:mod:`platoonlab.network.beacon_kernels`'s, the payload attacks
:mod:`platoonlab.attacks.payload_kernels`'s): the media stepped in the tick, and the
prescribed delays (mirroring :mod:`platoonlab.network.prescribed`'s constant shift; the
interpolated read is :mod:`platoonlab.network.delay_kernels`'s). Everything random (loss
and latency of each beacon, channel attacks, random-walk delays, falsification noise) is
drawn by numpy beforehand (:mod:`.plan`); these kernels do the deterministic part.

Arrays hold every run, run first; ``*_of_run`` take one run's slices, which the parts
of the tick work on (fields last: the view is (E, 4) per run).
"""

from __future__ import annotations

from collections import namedtuple

from numba.extending import overload

from ...core.jit import kernel, maximum, minimum, part
from ...core.jitable import compiled
from ...network.cv2x.platoon import platoon_step as sidelink_platoon_step
from ...network.beacon_kernels import FIELD_COUNT, copy_link, corrupt, mark_changed, queue_arrivals, ring_slot
from ...network.delay_kernels import delayed_point
from ...network.radio.frame import platoon_step

# The frame level's step (network/radio/frame.py) and the sidelink event level's
# (network/cv2x/platoon.py): the numpy engine's entry points themselves, so the two engines
# share one compilation and one cache entry of each medium.
frame_step = compiled(platoon_step, True)
sidelink_step = compiled(sidelink_platoon_step, True)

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
def prescribed_of_run(pres, b):
    return Prescribed(pres.shift, pres.table, pres.walk_column, pres.walk[b], pres.walk_step, pres.walk_bound,
                      pres.walk_draws[b])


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
    the numpy engine does); the links with an arrival at step k then join the slot's queue."""
    status = medium_step(medium, k, state[:, 0], beacons.pending)
    if status != 0:
        medium.fault[0] = status
    queue_arrivals(beacons, slot_k)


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
