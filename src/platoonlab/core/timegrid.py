"""The simulation time grid: integer steps of a fixed dt, so every schedule is exact."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError


MAX_STEPS = 50_000_000  # a run longer than this is a mistake, not a simulation


@dataclass(frozen=True)
class TimeGrid:
    """Uniform grid ``time[k] = k * dt`` for ``k = 0 .. n_steps``.

    dt: step [s]; duration: horizon [s]; record_every: recording period in steps.
    """

    dt: float
    n_steps: int
    record_every: int = 1

    @classmethod
    def build(cls, dt: float, duration: float, record_period: float | None = None) -> "TimeGrid":
        if not dt > 0:
            raise InputError("must be > 0", field="simulation.dt")
        if not duration > 0:
            raise InputError("must be > 0", field="simulation.duration")
        if duration / dt > MAX_STEPS:
            raise InputError(f"duration / dt = {duration / dt:.3g} steps; at most {MAX_STEPS:.0e} are allowed",
                             field="simulation.duration")
        n_steps = to_steps(duration, dt, "simulation.duration")
        if n_steps < 2:
            raise InputError(f"{duration:g} s is {n_steps} step(s) of dt = {dt:g} s; a run needs at least two",
                             field="simulation.duration")
        every = 1 if record_period is None else to_steps(record_period, dt, "simulation.record_period")
        if every < 1:
            raise InputError("must be at least one step", field="simulation.record_period")
        if every > n_steps:
            raise InputError(f"{record_period:g} s is longer than the run ({duration:g} s)",
                             field="simulation.record_period")
        return cls(dt=float(dt), n_steps=n_steps, record_every=every)

    @property
    def time(self) -> np.ndarray:
        """All grid instants [s], shape (n_steps + 1,)."""
        return np.arange(self.n_steps + 1) * self.dt

    @property
    def record_steps(self) -> np.ndarray:
        """Steps at which the state is recorded (always includes step 0)."""
        return np.arange(0, self.n_steps + 1, self.record_every)


def to_steps(value: float, dt: float, field: str, *, allow_zero: bool = True) -> int:
    """Convert a duration [s] to a whole number of steps, refusing values off the grid."""
    steps = value / dt
    if not np.isfinite(steps) or abs(steps) > 1e15:
        raise InputError(f"{value} s is {steps:.3g} steps of dt = {dt} s: not a usable number of steps", field=field)
    n = int(round(steps))
    if abs(steps - n) > 1e-6 * max(1.0, abs(steps)):
        raise InputError(f"{value} s is not a multiple of the step dt = {dt} s", field=field)
    if n < 0 or (n == 0 and not allow_zero):
        raise InputError(f"must be {'>= 0' if allow_zero else '> 0'} (got {value})", field=field)
    return n
