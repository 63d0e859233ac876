"""Leader profiles: a reference speed v_ref(t) [m/s] and acceleration a_ref(t) [m/s^2].

The leader is a lag vehicle like the others (seed: a_0' = -a_0/T plus a command). Its
command tracks the profile with PLEXE's cruise-control structure, a speed error
feedback (gain ``ccKp`` = 1 1/s in SUMO's CC model) plus the profile's acceleration as
feedforward:

    u_0(t) = a_ref(t) + k_v (v_ref(t) - v_0(t))

Every profile is evaluated once on the whole time grid before the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.series import read_series

KMH = 1.0 / 3.6


@dataclass(frozen=True)
class ConstantSpeed:
    speed: float  # [m/s]

    def reference(self, time: np.ndarray):
        return np.full_like(time, self.speed), np.zeros_like(time)


@dataclass(frozen=True)
class Trapezoid:
    """Accelerate at ``accel`` from ``v_initial`` to ``v_cruise`` starting at ``t_start``,
    cruise for ``cruise_time``, then decelerate at ``decel`` to ``v_final``.

    Speeds [m/s], rates [m/s^2] (both positive), times [s].
    """

    v_initial: float
    v_cruise: float
    v_final: float
    accel: float
    decel: float
    t_start: float
    cruise_time: float

    def reference(self, time: np.ndarray):
        t1 = self.t_start
        t2 = t1 + abs(self.v_cruise - self.v_initial) / self.accel
        t3 = t2 + self.cruise_time
        t4 = t3 + abs(self.v_cruise - self.v_final) / self.decel
        up = np.sign(self.v_cruise - self.v_initial) * self.accel
        down = np.sign(self.v_final - self.v_cruise) * self.decel
        v = np.select(
            [time < t1, time < t2, time < t3, time < t4],
            [self.v_initial, self.v_initial + up * (time - t1), self.v_cruise,
             self.v_cruise + down * (time - t3)],
            self.v_final,
        )
        a = np.select([time < t1, time < t2, time < t3, time < t4], [0.0, up, 0.0, down], 0.0)
        return v.astype(float), a.astype(float)


@dataclass(frozen=True)
class Sinusoid:
    """PLEXE's sinusoidal leader: v = mean + amplitude sin(2 pi f (t - t_start)) for t >= t_start;
    from ``t_brake`` on (if finite), braking at ``decel`` [m/s^2] from the speed reached down to 0.

    Defaults are PLEXE's: 100 km/h +- 10 km/h at 0.2 Hz.
    """

    mean: float = 100 * KMH
    amplitude: float = 10 * KMH
    frequency: float = 0.2
    t_start: float = 0.0
    t_brake: float = np.inf
    decel: float = 0.0

    def reference(self, time: np.ndarray):
        w = 2 * np.pi * self.frequency
        on = time >= self.t_start
        phase = w * (time - self.t_start)
        v = self.mean + np.where(on, self.amplitude * np.sin(phase), 0.0)
        a = np.where(on, self.amplitude * w * np.cos(phase), 0.0)
        if np.isfinite(self.t_brake):
            t0 = self.t_brake
            v0 = self.mean + (self.amplitude * np.sin(w * (t0 - self.t_start)) if t0 >= self.t_start else 0.0)
            braking = time >= t0
            v = np.where(braking, np.maximum(v0 - self.decel * (time - t0), 0.0), v)
            a = np.where(braking & (v > 0.0), -self.decel, np.where(braking, 0.0, a))
        return v, a


@dataclass(frozen=True)
class EmergencyBraking:
    """Cruise at ``speed``, then from ``t_brake`` brake at ``decel`` [m/s^2] down to ``v_final``."""

    speed: float
    t_brake: float
    decel: float
    v_final: float = 0.0

    def reference(self, time: np.ndarray):
        t_end = self.t_brake + (self.speed - self.v_final) / self.decel
        braking = (time >= self.t_brake) & (time < t_end)
        v = np.where(time < self.t_brake, self.speed,
                     np.maximum(self.speed - self.decel * (time - self.t_brake), self.v_final))
        a = np.where(braking, -self.decel, 0.0)
        return v, a


@dataclass(frozen=True)
class SpeedTrace:
    """Piecewise-linear speed through the samples (t_k, v_k); held before and after.

    time [s] strictly increasing, speed [m/s]; a_ref is the slope of the current segment.
    """

    time: np.ndarray
    speed: np.ndarray

    def reference(self, time: np.ndarray):
        v = np.interp(time, self.time, self.speed)
        slopes = np.diff(self.speed) / np.diff(self.time)
        seg = np.searchsorted(self.time, time, side="right") - 1
        inside = (seg >= 0) & (seg < len(slopes))
        a = np.where(inside, slopes[np.clip(seg, 0, len(slopes) - 1)], 0.0)
        return v, a


def read_speed_csv(path: str | Path, field: str = "leader.file") -> SpeedTrace:
    """A leader speed trace from a ``time,speed`` CSV ([s], [m/s])."""
    time, speed = read_series(path, "speed", field=field, nonnegative=True)
    return SpeedTrace(time=time, speed=speed)


WLTC_PHASES = ("low", "medium", "high", "extra_high")


def wltc_class3b(phases: list[str] | tuple[str, ...] = WLTC_PHASES) -> SpeedTrace:
    """The WLTC class 3b trace (UNECE GTR No. 15, 1 Hz), selected phases in the order given.

    Phases are concatenated and re-timed to start at t = 0. The packaged copy is
    ``vehicles/data/wltc-class3b-speed.csv`` (speed in km/h, converted to m/s).
    """
    table = _wltc_table()
    parts = []
    for phase in phases:
        if phase not in WLTC_PHASES:
            raise InputError(f"unknown WLTC phase {phase!r}; expected one of {', '.join(WLTC_PHASES)}",
                             field="leader.phases")
        parts.append(table[phase])
    speed = np.concatenate(parts) * KMH
    return SpeedTrace(time=np.arange(speed.size, dtype=float), speed=speed)


def _wltc_table() -> dict[str, np.ndarray]:
    text = resources.files("platoonlab.vehicles").joinpath("data/wltc-class3b-speed.csv").read_text()
    rows = [r for r in text.splitlines() if r and not r.startswith("#")][1:]
    by_phase: dict[str, list[float]] = {p: [] for p in WLTC_PHASES}
    for row in rows:
        _, speed, phase = row.split(",")
        by_phase[phase.strip()].append(float(speed))
    return {p: np.asarray(v) for p, v in by_phase.items()}
