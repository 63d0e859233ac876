"""Collision monitoring for the numpy engine and a deployed run's log: every step, the
kernel that the compiled tick inlines (core/collision_kernels.py) checks every run.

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
    at the end, then ``min_gap`` (B, N-1) [m] and ``events``."""

    def __init__(self, n_runs: int, length: np.ndarray, dt: float):
        self.dt = dt
        self.col = empty_collisions(n_runs, length)
        self.step = 0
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
        col = self.col
        if col.count.size and col.count.max() + col.min_gap.shape[1] > col.step.shape[1]:
            drain(col, self._onsets)
        if self._check is None:
            self._check = FirstTypes(kernel_module("platoonlab.core.collision_kernels").check_runs)
        self._check(col, np.ascontiguousarray(state, dtype=float), self.step)
        self.step += 1

    def flush(self) -> None:
        drain(self.col, self._onsets)
