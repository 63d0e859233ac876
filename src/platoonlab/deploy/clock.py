"""A monotonic scheduler at the control period, measuring every release and deadline.

Tick k is released at ``start + k dt`` on CLOCK_MONOTONIC and must end before tick k+1 is
released. The loop sleeps to each release (``time.sleep``: clock_nanosleep on Linux);
its jitter is how late it wakes, ``woke - release``. A tick that ends after the next
release is a deadline miss. A loop that falls more than ``max_behind`` periods behind
(a process stopped by SIGSTOP, a machine swapping) does not run the ticks it missed: it
skips to the newest release, and those steps are reported as skipped (the vehicle's plant
still moves through them, under its held command: vehicle.py).
"""

from __future__ import annotations

import time
from dataclasses import dataclass


@dataclass
class Tick:
    step: int  # k
    release_ns: int  # CLOCK_MONOTONIC [ns]
    woke_ns: int
    skipped: int  # steps skipped just before this one


class Scheduler:
    def __init__(self, start_ns: int, period_s: float, max_behind: int = 10):
        self.start_ns = int(start_ns)
        self.period_ns = int(round(period_s * 1e9))
        self.max_behind = int(max_behind)
        self.step = -1

    def release_of(self, step: int) -> int:
        return self.start_ns + step * self.period_ns

    def next(self) -> Tick:
        """Sleep to the next release and return its tick (skipping steps if far behind)."""
        step = self.step + 1
        now = time.monotonic_ns()
        newest = (now - self.start_ns) // self.period_ns
        skipped = 0
        if newest - step > self.max_behind:
            skipped = int(newest - step)
            step = int(newest)
        release = self.release_of(step)
        wait = release - now
        if wait > 0:
            time.sleep(wait * 1e-9)
        self.step = step
        return Tick(step, release, time.monotonic_ns(), skipped)

    def missed(self, tick: Tick, end_ns: int) -> bool:
        """Whether the tick ended after the next release (a deadline miss)."""
        return end_ns > self.release_of(tick.step + 1)
