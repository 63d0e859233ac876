"""External disturbances w_i(t) on the acceleration channel (E = [0 0 1]^T in the seed).

Petrillo 2018, "Robustness w.r.t. External Disturbances": x_i' = A x_i + B u_i + E w_i,
so w_i adds to a_i' directly. The seed lists the amplitudes of its sinusoids in m/s^2;
dimensionally w_i is a jerk [m/s^3]. platoonlab keeps the seed's numbers as given.
Each disturbance is evaluated on the time grid before the loop: shape (K+1,) per vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SinusoidDisturbance:
    """w = amplitude sin(omega t + phase) for t >= t_start (seed: A_i sin(t), t >= 20 s)."""

    amplitude: float
    omega: float = 1.0  # [rad/s]
    phase: float = 0.0  # [rad]
    t_start: float = 0.0  # [s]

    def evaluate(self, time: np.ndarray) -> np.ndarray:
        return np.where(time >= self.t_start, self.amplitude * np.sin(self.omega * time + self.phase), 0.0)


@dataclass(frozen=True)
class StepDisturbance:
    """w = value for t_start <= t < t_end."""

    value: float
    t_start: float = 0.0
    t_end: float = np.inf

    def evaluate(self, time: np.ndarray) -> np.ndarray:
        return np.where((time >= self.t_start) & (time < self.t_end), self.value, 0.0)


@dataclass(frozen=True)
class ConstantDisturbance:
    """w = value all the time (a slope- or wind-like bias)."""

    value: float

    def evaluate(self, time: np.ndarray) -> np.ndarray:
        return np.full_like(time, self.value)


@dataclass(frozen=True)
class TraceDisturbance:
    """w interpolated linearly through samples (t_k, w_k); zero outside the trace."""

    time: np.ndarray
    value: np.ndarray

    def evaluate(self, time: np.ndarray) -> np.ndarray:
        return np.interp(time, self.time, self.value, left=0.0, right=0.0)
