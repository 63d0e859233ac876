"""Collision checking, written once for both engines: the compiled tick inlines
:func:`check_collisions` for its run, the numpy engine calls :func:`check_block` for every
run over a block of recorded steps (core/collisions.CollisionMonitor).

Follower i's bumper gap is r_{i-1} - L_{i-1} - r_i; a gap <= 0 is contact. Per run the
smallest gap of each follower is kept, and each onset of contact (a step in contact after
one that was not) is written into the run's buffer: count[b] of them in step/vehicle/gap[b, :],
which the caller empties before it could overflow (at most N - 1 onsets a step).
"""

from __future__ import annotations

from collections import namedtuple

from .kernels import kernel, minimum, part

# length (N,); min_gap, in_contact (B, N-1); count (B,); step, vehicle, gap (B, capacity)
Collisions = namedtuple("Collisions", "length min_gap in_contact count step vehicle gap")


@kernel
def collisions_of_run(col, b):
    return Collisions(col.length, col.min_gap[b], col.in_contact[b], col.count[b:b + 1], col.step[b],
                      col.vehicle[b], col.gap[b])


@part
def check_collisions(col, state, k):
    """One step k of one run (state (N, 4), col of collisions_of_run): smallest gap and each onset of contact."""
    for i in range(1, state.shape[0]):
        gap = state[i - 1, 0] - state[i, 0]
        gap = gap - col.length[i - 1]
        col.min_gap[i - 1] = minimum(col.min_gap[i - 1], gap)
        contact = gap <= 0.0
        if contact and not col.in_contact[i - 1]:
            n = col.count[0]
            col.step[n], col.vehicle[n], col.gap[n] = k, i, gap
            col.count[0] = n + 1
        col.in_contact[i - 1] = contact


@kernel
def check_block(col, block, first):
    """check_collisions for every run at the steps first, first + 1, ... of ``block``
    (S, B, N, 1): positions, recorded a block at a time by the numpy engine. Returns the
    steps checked: all S, or fewer where a run's buffer could overflow (the caller empties
    it and calls again with the rest)."""
    steps, runs, n = block.shape[0], block.shape[1], block.shape[2]
    capacity = col.step.shape[1]
    for s in range(steps):
        for b in range(runs):
            if col.count[b] + n - 1 > capacity:
                return s
        for b in range(runs):
            check_collisions(collisions_of_run(col, b), block[s, b], first + s)
    return steps
