"""The compiled tick: the loop of :func:`platoonlab.core.engine.simulate_numpy`, one run
at a time, over a block of steps.

Per step k of run b, in the reference's order: link view (beacons or prescribed delays,
payload attacks) -> controller -> leader command and saturation -> collision check ->
recording -> integrator into the history slot of step k+1.

Arguments that do not apply are None (e.g. ``resilient`` for a CACC run); Numba then
compiles the loop without that branch, so a scenario compiles only the kernels it uses.
"""

from __future__ import annotations

from collections import namedtuple

from ..history import CTL
from . import adaptive as adaptive_kernels
from . import plant as plant_kernels
from . import plexe as plexe_kernels
from . import resilient as resilient_kernels
from ._jit import kernel, minimum, part
from .network import beacon_view, prescribed_view

# every: recording period [steps]; states (R, B, N, 4), age (R, B, E), link_records (R, Q, B, E).
Recording = namedtuple("Recording", "every states age link_records")
# Onsets of contact (bumper gap <= 0) of run b: count[b] of them in step/vehicle/gap[b, :].
Collisions = namedtuple("Collisions", "length min_gap in_contact count step vehicle gap")


@part
def check_collisions(col, state, b, k):
    """CollisionMonitor.record for one step: smallest gap and each onset of contact."""
    for i in range(1, state.shape[0]):
        gap = state[i - 1, 0] - state[i, 0]
        gap = gap - col.length[i - 1]
        col.min_gap[b, i - 1] = minimum(col.min_gap[b, i - 1], gap)
        contact = gap <= 0.0
        if contact and not col.in_contact[b, i - 1]:
            n = col.count[b]
            col.step[b, n], col.vehicle[b, n], col.gap[b, n] = k, i, gap
            col.count[b] = n + 1
        col.in_contact[b, i - 1] = contact


@part
def record(rec, state, view, u, b, row):
    for i in range(state.shape[0]):
        for f in range(CTL):
            rec.states[row, b, i, f] = state[i, f]
        rec.states[row, b, i, CTL] = u[b, i]
    for e in range(view.age.shape[1]):
        rec.age[row, b, e] = view.age[b, e]


@kernel
def run_block(first_run, last_run, k0, stop, n_steps, dt, next_step, history, ends, view, beacons, prescribed,
              payload, adaptive, resilient, plexe, plant, u, collisions, recording):
    """Advance runs [first_run, last_run) from next_step[b] up to step ``stop`` (excluded).

    A run stops early, with next_step[b] at the step it did not start, when its collision
    buffer could overflow during that step; the caller empties it and calls again.
    """
    depth = history.shape[1]
    n = u.shape[1]
    capacity = collisions.step.shape[1]
    every = recording.every
    for b in range(first_run, last_run):
        k = next_step[b]
        slot = k % depth  # history slot of step k, then advanced without a division
        row = -(-k // every)  # next recording row, and its step
        next_record = row * every
        while k < stop:
            if collisions.count[b] + n - 1 > capacity:
                break
            following = slot + 1 if slot + 1 < depth else 0
            state = history[b, slot]
            if beacons is not None:
                beacon_view(beacons, payload, ends, history, b, k, k0, slot, dt, view)
            if prescribed is not None:
                prescribed_view(prescribed, payload, ends, history, b, k, k0, slot, dt, view)
            if adaptive is not None:
                adaptive_kernels.command(adaptive, ends, view, b, u)
            if resilient is not None:
                resilient_kernels.command(resilient, ends, view, state, b, k * dt, u)
            if plexe is not None:
                plexe_kernels.radar(plexe, state, b, k - k0)
                plexe_kernels.command(plexe, ends, view, state, b, u)
            plant_kernels.command(plant, state, b, k, u)
            check_collisions(collisions, state, b, k)
            if k == next_record:
                record(recording, state, view, u, b, row)
                if adaptive is not None:
                    adaptive_kernels.record(adaptive, b, row, recording.link_records)
                if resilient is not None:
                    resilient_kernels.record(resilient, b, row, recording.link_records)
                row += 1
                next_record += every
            if k < n_steps:
                plant_kernels.advance(plant, state, k, u[b], history[b, following])
            k += 1
            slot = following
        next_step[b] = k
