"""Ring buffer of past vehicle states, for beacons and delayed reads.

Fields are stacked on the last axis in the order of :data:`FIELDS`; the buffer holds
``depth`` consecutive steps, shape (depth, B, N, F). Steps before 0 read as the
initial state (the constant initial function of a delay system).
"""

from __future__ import annotations

import numpy as np

FIELDS = ("position", "speed", "acceleration", "control")
POS, SPD, ACC, CTL = range(4)


class StateHistory:
    def __init__(self, depth: int, initial: np.ndarray):
        """initial: (B, N, F) state at step 0."""
        self.depth = int(depth)
        self.buffer = np.repeat(initial[None], self.depth, axis=0)

    def slot(self, k: int) -> np.ndarray:
        """The (B, N, F) array that holds step k: write step k's state into it, in order."""
        return self.buffer[k % self.depth]

    def at_steps(self, steps: np.ndarray, runs: np.ndarray, vehicles: np.ndarray) -> np.ndarray:
        """States (*shape, F) at integer steps for (run, vehicle) index arrays of one shape.

        Steps < 0 read step 0.
        """
        return self.buffer[np.maximum(steps, 0) % self.depth, runs, vehicles]
