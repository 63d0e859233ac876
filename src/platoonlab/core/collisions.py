"""Collision monitoring for the numpy engine and a deployed run's log: the check the compiled
tick inlines (core/collision_kernels.py), run over every run a block of recorded steps at a time.

Follower i's gap is r_{i-1} - L_{i-1} - r_i; a gap <= 0 is a collision, reported once at
its onset; the smallest gap of each follower is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collision_kernels import Collisions
from .jitable import FirstTypes, kernel_module

# Contact onsets a run holds before they are handed over (at least one step's worth).
COLLISION_BUFFER = 64
BLOCK = 256  # steps of positions the numpy engine checks at once


@dataclass
class CollisionEvent:
    run: int
    vehicle: int  # the follower whose front reached its predecessor's rear
    time: float  # [s]
    gap: float  # [m] bumper gap at detection (<= 0)


def empty_collisions(n_runs: int, length: np.ndarray) -> Collisions:
    """The arrays of :class:`~.collision_kernels.Collisions` for n_runs runs of len(length) vehicles."""
    n = length.size
    capacity = max(COLLISION_BUFFER, 2 * (n - 1))
    return Collisions(length=np.ascontiguousarray(length, dtype=float), min_gap=np.full((n_runs, n - 1), np.inf),
                      in_contact=np.zeros((n_runs, n - 1), np.bool_), count=np.zeros(n_runs, np.int64),
                      step=np.zeros((n_runs, capacity), np.int64), vehicle=np.zeros((n_runs, capacity), np.int64),
                      gap=np.zeros((n_runs, capacity)))


def drain(col: Collisions, onsets: list) -> None:
    """Move the onsets held in ``col`` to ``onsets`` as (step, run, vehicle, gap), emptying the buffers."""
    for b in np.flatnonzero(col.count):
        n = col.count[b]
        onsets += [(int(s), int(b), int(i), float(g)) for s, i, g in zip(col.step[b, :n], col.vehicle[b, :n],
                                                                          col.gap[b, :n])]
        col.count[b] = 0


def collision_events(onsets: list, dt: float) -> list[CollisionEvent]:
    """The events of (step, run, vehicle, gap) onsets, in order of step, run and vehicle."""
    return [CollisionEvent(run, vehicle, step * dt, gap) for step, run, vehicle, gap in sorted(onsets)]


class CollisionMonitor:
    """Checks every run at every recorded step (``record``, steps 0, 1, ...); ``flush``
    at the end, then ``min_gap`` (B, N-1) [m] and ``events``. Positions are kept for a
    block of steps and checked by one kernel call per block (a call per step cost more
    than the numpy loop's whole step for a small platoon)."""

    def __init__(self, n_runs: int, length: np.ndarray, dt: float):
        self.dt = dt
        self.col = empty_collisions(n_runs, length)
        self.block = np.empty((BLOCK, n_runs, length.size, 1))
        self.filled = 0
        self.first_step = 0
        self._onsets: list = []
        self._check = None

    @property
    def min_gap(self) -> np.ndarray:
        return self.col.min_gap

    @property
    def events(self) -> list[CollisionEvent]:
        return collision_events(self._onsets, self.dt)

    def record(self, state: np.ndarray) -> None:
        """The (B, N, F) state of the next step (position first)."""
        self.block[self.filled, :, :, 0] = state[..., 0]
        self.filled += 1
        if self.filled == BLOCK:
            self._check_block()

    def flush(self) -> None:
        self._check_block()
        drain(self.col, self._onsets)

    def _check_block(self) -> None:
        if self._check is None:
            self._check = FirstTypes(kernel_module("platoonlab.core.collision_kernels").check_block)
        done = 0
        while done < self.filled:
            done += self._check(self.col, self.block[done:self.filled], self.first_step + done)
            drain(self.col, self._onsets)
        self.first_step += self.filled
        self.filled = 0
