"""The compiled tick: the loop of :func:`platoonlab.engine.simulate_numpy`, one run
at a time, over a block of steps.

Per step k of run b, in the reference's order: link view (beacons or prescribed delays,
payload attacks) -> controller -> safety envelope -> leader command and saturation -> collision check ->
recording -> integrator into the history slot of step k+1.

Arguments that do not apply are None (e.g. ``resilient`` for a CACC run, ``lag`` for the
ZOH integrator); Numba then compiles the loop without that branch, so a scenario
compiles only the kernels it uses.
"""

from __future__ import annotations

from collections import namedtuple

from ...attacks.payload_kernels import payload_of_run
from ...control import adaptive_kernels, envelope_kernels, plexe_kernels, resilient_kernels
from ...core.collision_kernels import check_collisions, collisions_of_run
from ...core.history import CTL
from ...core.jit import kernel, part
from ...vehicles import plant_kernels
from . import adaptive as adaptive_commands
from . import laws as law_kernels
from .network import (beacon_view, beacons_of_run, frame_beacons, prescribed_of_run, prescribed_view,
                      ring_slot, view_of_run)

# every: recording period [steps]; states (B, R, N, 4), age (B, R, E), link_records (B, R, Q, E)
# and link_flat, its (B, R, Q E) view; vehicle_records (B, R, P, N).
Recording = namedtuple("Recording", "every states age link_records link_flat vehicle_records")
@kernel
def recording_of_run(rec, b):
    return Recording(rec.every, rec.states[b], rec.age[b], rec.link_records[b], rec.link_flat[b],
                     rec.vehicle_records[b])


@part
def record(rec, state, view, u, row):
    out = rec.states[row]
    for i in range(state.shape[0]):
        # All four fields (one vector move), then the control over it: this step's command.
        for f in range(CTL + 1):
            out[i, f] = state[i, f]
        out[i, CTL] = u[i]
    for e in range(view.age.size):
        rec.age[row, e] = view.age[e]


@kernel
def run_block(first_run, last_run, k0, stop, n_steps, dt, next_step, history, ends, view, beacons, prescribed,
              payload, adaptive, resilient, plexe, law, plant, zoh, lag, envelope, u, collisions, recording, medium):
    """Advance runs [first_run, last_run) from next_step[b] up to step ``stop`` (excluded).

    ``medium``: the medium of the one run given (network.FrameRun: 802.11p's frame level;
    network.SidelinkRun: the C-V2X event level), else None.

    A run stops early, with next_step[b] at the step it did not start, when its collision
    buffer could overflow during that step; the caller empties it and calls again.
    """
    depth = history.shape[1]
    n = u.shape[1]
    capacity = collisions.step.shape[1]
    every = recording.every
    for b in range(first_run, last_run):
        # One run's slices, so that the parts index without the run axis.
        hist, v, u_b = history[b], view_of_run(view, b), u[b]
        col, rec, attacks = collisions_of_run(collisions, b), recording_of_run(recording, b), payload_of_run(payload, b)
        if beacons is not None:
            beacons_b = beacons_of_run(beacons, b)
        shift = -1
        if prescribed is not None:
            prescribed_b = prescribed_of_run(prescribed, b)
            shift = prescribed_b.shift
        # A PLEXE law under a constant delay without payload attacks reads the history's
        # row of step k - shift itself, instead of a copy of it per link.
        direct = plexe is not None and shift >= 0 and attacks.kind.size == 0
        if adaptive is not None:
            adaptive_b = adaptive_kernels.of_run(adaptive, b)
        if resilient is not None:
            resilient_b = resilient_kernels.of_run(resilient, b)
        if plexe is not None:
            plexe_b = plexe_kernels.of_run(plexe, b)
        # What the law reads besides its links' copies (see View): the adaptive law reads the
        # receiver's own copies and no ages; a component says so (link_reads).
        reads_age = adaptive is None
        own_copies = adaptive is not None
        if law is not None:
            law_b = law_kernels.of_run(law, b)
            reads_age = law.context.reads_age
            own_copies = law.context.reads_own
        k = next_step[b]
        slot = k % depth  # history slot of step k, then advanced without a division
        row = -(-k // every)  # next recording row, and its step
        next_record = row * every
        while k < stop:
            if col.count[0] + n - 1 > capacity:
                break
            following = slot + 1 if slot + 1 < depth else 0
            state = hist[slot]
            if medium is not None:
                frame_beacons(medium, beacons_b, state, k, slot)
            if beacons is not None:
                # Ages are computed every step only for a law that reads them, else only to be recorded.
                beacon_view(beacons_b, attacks, ends, hist, k, k0, slot, dt, v, reads_age or k == next_record,
                            own_copies, adaptive is not None)
            if prescribed is not None:
                prescribed_view(prescribed_b, attacks, ends, hist, k, k0, slot, dt, v, own_copies, adaptive is not None,
                                not direct)
            if adaptive is not None:
                adaptive_commands.command(adaptive_b, v, u_b, plant, zoh is not None)
            if resilient is not None:
                resilient_kernels.command(resilient_b, ends, v, state, k * dt, u_b)
            if plexe is not None:
                plexe_kernels.radar(plexe_b, state, k - k0)
                snd = hist[ring_slot(max(k - shift, 0), k, slot, depth)] if direct else v.sender
                plexe_kernels.command(plexe_b, ends, v, snd, direct, state, u_b)
            if law is not None:
                law_kernels.step(law_b, v, state, k, k - k0, dt, u_b)
            v.n_changed[0] = 0  # the controller has read this step's new copies
            if envelope is not None:  # the safety stage after the law
                envelope_kernels.apply(envelope, state, u_b)
            plant_kernels.leader_command(plant, state, k, u_b)
            if zoh is not None:  # one of zoh and lag: each test prunes where its argument is None
                if adaptive is None:
                    plant_kernels.clip(plant, u_b)
                else:  # the law has clipped the others' commands (adaptive.command)
                    plant_kernels.clip_one(plant, u_b, 0)
            if lag is not None:
                plant_kernels.lag_command(plant, lag, state, u_b)
            check_collisions(col, state, k)
            if k == next_record:
                record(rec, state, v, u_b, row)
                if adaptive is not None:
                    adaptive_kernels.record(adaptive_b, row, rec.link_flat)
                if resilient is not None:
                    resilient_kernels.record(resilient_b, row, rec.link_records)
                if law is not None:
                    law_kernels.record_step(law_b, v, state, k, dt, row, rec.link_records, rec.vehicle_records)
                row += 1
                next_record += every
            if k < n_steps:
                if zoh is not None:
                    plant_kernels.zoh_advance(plant, zoh, state, k, u_b, hist[following])
                if lag is not None:
                    plant_kernels.lag_advance(plant, lag, state, k, u_b, hist[following])
            k += 1
            slot = following
        next_step[b] = k
