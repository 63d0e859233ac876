"""When an attack is active: from ``start`` to ``stop``, optionally in periodic windows.

With ``period`` set, the attack is on for ``duration`` seconds at the start of every
period: [start + n period, start + n period + duration) for n = 0, 1, ... (and before
``stop``). Written once, in ``attack_active``, which the compiled tick calls per copy and
:meth:`Schedule.active` over arrays of instants.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..core.kernels import kernel


@kernel
def attack_active(t, window, a):
    """Is attack a (row a of ``window``: start, stop, period or 0, duration) on at t [s]?"""
    on = t >= window[a, 0] and t < window[a, 1]
    if window[a, 2] > 0.0:
        on = on and ((t - window[a, 0]) % window[a, 2]) < window[a, 3]
    return on


@kernel
def active_at(times, window, out):
    """attack_active of row 0 of ``window`` at every instant of ``times`` (1-D) into ``out``."""
    for i in range(times.size):
        out[i] = attack_active(times[i], window, 0)


def schedule_window(schedule: "Schedule") -> tuple[float, float, float, float]:
    """A Schedule as the kernels read it: (start, stop, period or 0, duration or 0)."""
    return (schedule.start, schedule.stop, 0.0 if schedule.period is None else schedule.period,
            0.0 if schedule.duration is None else schedule.duration)


@dataclass(frozen=True)
class Schedule:
    start: float = 0.0  # [s]
    stop: float = np.inf  # [s]
    period: float | None = None  # [s]
    duration: float | None = None  # [s], with period

    @cached_property
    def _window(self) -> np.ndarray:
        return np.array([schedule_window(self)], dtype=np.float64)

    def active(self, t):
        """Boolean (same shape as t): is the attack on at time(s) t [s]?"""
        t = np.asarray(t, dtype=np.float64)
        flat = np.ascontiguousarray(t).reshape(-1)
        out = np.empty(flat.size, dtype=np.bool_)
        active_at(flat, self._window, out)
        return out.reshape(t.shape) if t.ndim else out[0]
