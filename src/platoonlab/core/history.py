"""Ring buffer of past vehicle states, for beacons and delayed reads.

Fields are stacked on axis 0 in the order of :data:`FIELDS`; the buffer holds
``depth`` consecutive steps, shape (depth, F, B, N). Steps before 0 read as the
initial state (the constant initial function of a delay system).
"""

from __future__ import annotations

import numpy as np

FIELDS = ("position", "speed", "acceleration", "control")
POS, SPD, ACC, CTL = range(4)


class StateHistory:
    def __init__(self, depth: int, initial: np.ndarray):
        """initial: (F, B, N) state at step 0."""
        self.depth = int(depth)
        self.buffer = np.repeat(initial[None], self.depth, axis=0)
        self.latest = 0

    def write(self, k: int, fields: np.ndarray) -> None:
        """Store the (F, B, N) state of step k (steps must be written in order)."""
        self.buffer[k % self.depth] = fields
        self.latest = k

    def at_steps(self, steps: np.ndarray, runs: np.ndarray, vehicles: np.ndarray) -> np.ndarray:
        """States (F, *shape) at integer steps for (run, vehicle) index arrays of one shape.

        Steps < 0 read step 0.
        """
        steps = np.maximum(steps, 0)
        # Advanced indices around a slice put the field axis last: move it to the front.
        return np.moveaxis(self.buffer[steps % self.depth, :, runs, vehicles], -1, 0)
