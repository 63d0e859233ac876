"""What a vehicle measures on board, without the network: its own state and its radar.

The radar sees the vehicle physically ahead: the bumper gap r_{i-1} - L_{i-1} - r_i [m] and
the relative speed v_{i-1} - v_i [m/s], now (no communication delay), optionally with
Gaussian noise (``RadarNoise``). The leader sees nothing ahead: gap = inf, relative speed 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.jitable import FirstTypes, kernel_module
from ..core.rng import RunKey, RandomStream

NO_DRAWS = np.zeros((0, 0))  # the radar kernel's noise draws of a radar without noise


@dataclass(frozen=True)
class RadarNoise:
    gap_std: float = 0.0  # [m]
    speed_std: float = 0.0  # [m/s]

    @property
    def active(self) -> bool:
        return self.gap_std > 0 or self.speed_std > 0


@dataclass
class Sensors:
    own: np.ndarray  # (B, N, 4) every vehicle's current r, v, a and the command of the last step
    gap: np.ndarray  # (B, N) radar gap to the vehicle ahead [m]; inf for the leader
    rel_speed: np.ndarray  # (B, N) radar v_ahead - v [m/s]; 0 for the leader
    time: float = 0.0  # [s]


class Radar:
    """Fills :class:`Sensors` each step from the true state (plus noise)."""

    def __init__(self, length: np.ndarray, keys: list[RunKey], noise: RadarNoise | None = None):
        n_runs, n = len(keys), length.size
        self.length = np.ascontiguousarray(length, dtype=float)
        self._measure = None
        self.sensors = Sensors(own=np.zeros((n_runs, n, 4)), gap=np.full((n_runs, n), np.inf),
                               rel_speed=np.zeros((n_runs, n)))
        self.noise = noise if noise is not None and noise.active else None
        if self.noise is not None:
            self.gap_draws = RandomStream(keys, "radar/gap", n - 1, distribution="normal")
            self.speed_draws = RandomStream(keys, "radar/speed", n - 1, distribution="normal")

    def own_only(self, state: np.ndarray, time: float) -> Sensors:
        """For controllers without a radar: only the own state is refreshed."""
        self.sensors.own = state
        self.sensors.time = time
        return self.sensors

    def measure(self, state: np.ndarray, time: float) -> Sensors:
        """The radar kernel (plexe_kernels.radar_into, the compiled tick's) on every run."""
        s = self.sensors
        s.own = state
        s.time = time
        if self._measure is None:
            self._measure = FirstTypes(kernel_module("platoonlab.control.plexe_kernels").radar_runs)
        if self.noise is not None:
            gap_noise, speed_noise = self.gap_draws.draw(), self.speed_draws.draw()
            gap_std, speed_std = float(self.noise.gap_std), float(self.noise.speed_std)
        else:
            gap_noise = speed_noise = NO_DRAWS
            gap_std = speed_std = 0.0
        self._measure(s.gap, s.rel_speed, self.length, np.ascontiguousarray(state, dtype=float),
                      np.ascontiguousarray(gap_noise, dtype=float), np.ascontiguousarray(speed_noise, dtype=float),
                      gap_std, speed_std)
        return s
