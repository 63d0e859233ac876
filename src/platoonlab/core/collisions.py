"""Collision monitoring: bumper gaps every step, checked a block of steps at a time.

Follower i's gap is r_{i-1} - L_{i-1} - r_i; a gap <= 0 is a collision. Gaps are written
each step into a block buffer (one subtraction) and the block is scanned when full, so
the smallest gap and every collision onset are exact to the step while the loop does
no reductions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BLOCK = 256


@dataclass
class CollisionEvent:
    run: int
    vehicle: int  # the follower whose front reached its predecessor's rear
    time: float  # [s]
    gap: float  # [m] bumper gap at detection (<= 0)


class CollisionMonitor:
    def __init__(self, n_runs: int, length: np.ndarray, dt: float):
        self.length_ahead = length[:-1]
        self.dt = dt
        self.gaps = np.empty((BLOCK, n_runs, length.size - 1))
        self.filled = 0
        self.first_step = 0
        self.min_gap = np.full((n_runs, length.size - 1), np.inf)  # (B, N-1) [m]
        self.in_contact = np.zeros((n_runs, length.size - 1), dtype=bool)
        self.events: list[CollisionEvent] = []

    def record(self, position: np.ndarray) -> None:
        """Gaps of the (B, N) front positions of the next step."""
        gap = self.gaps[self.filled]
        np.subtract(position[:, :-1], position[:, 1:], out=gap)
        gap -= self.length_ahead
        self.filled += 1
        if self.filled == BLOCK:
            self.flush()

    def flush(self) -> None:
        """Scan the recorded steps: update the minimum gap and collect collision onsets."""
        if not self.filled:
            return
        block = self.gaps[: self.filled]
        np.minimum(self.min_gap, block.min(axis=0), out=self.min_gap)
        contact = block <= 0.0
        if contact.any():
            before = np.concatenate([self.in_contact[None], contact[:-1]])
            for s, b, i in zip(*np.nonzero(contact & ~before)):
                self.events.append(CollisionEvent(int(b), int(i) + 1, (self.first_step + s) * self.dt,
                                                  float(block[s, b, i])))
        self.in_contact = contact[-1].copy()
        self.first_step += self.filled
        self.filled = 0
