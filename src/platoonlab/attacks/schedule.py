"""When an attack is active: from ``start`` to ``stop``, optionally in periodic windows.

With ``period`` set, the attack is on for ``duration`` seconds at the start of every
period: [start + n period, start + n period + duration) for n = 0, 1, ... (and before
``stop``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Schedule:
    start: float = 0.0  # [s]
    stop: float = np.inf  # [s]
    period: float | None = None  # [s]
    duration: float | None = None  # [s], with period

    def active(self, t):
        """Boolean (same shape as t): is the attack on at time(s) t [s]?"""
        t = np.asarray(t, dtype=float)
        on = (t >= self.start) & (t < self.stop)
        if self.period is not None:
            phase = np.mod(t - self.start, self.period)
            on &= phase < self.duration
        return on
