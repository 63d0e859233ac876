"""The plants the DMPC loop drives: the linear model (9)-(10) or the nonlinear vehicle.

:class:`LinearPlant`: x(k+1) = A_i x(k) + B_i u(k), eqs. (9)-(10), the controller's own model.

:class:`NonlinearPlant`: the nonlinear longitudinal dynamics (1)-(6) on a level road,
p' = v, v' = a, a' = f_i(v, a) + g_i c_i, driven by the feedback-linearizing throttle (7)
c_i = u m^_i + rho A_i c_di v^2 / 2 + c_r m^_i g + varsigma_i rho A_i c_di v a, which the
vehicle's low-level loop evaluates continuously from its measured (v, a) while the DMPC
input u is held over the sample T. The controller's mass estimate m^_i = (1 + mass_error) m_i
(model mismatch; 0 gives the exact linearization a' = (u - a) / varsigma_i, eq. (8)).
Integrated by classical RK4 with ``substeps`` steps per T.

With the exact mass, the plant is the continuous-time lag model (8) under a zero-order
hold, which the printed forward-Euler discretization (10) approximates (the difference is
O(T / varsigma_i) per step; see docs/dmpc.md for the measured closed-loop difference).
"""

from __future__ import annotations

import numpy as np

from .model import DmpcVehicle


class LinearPlant:
    def __init__(self, vehicle: DmpcVehicle, T: float):
        self.A, self.B = vehicle.discrete(T)

    def step(self, x: np.ndarray, u: float) -> np.ndarray:
        return self.A @ x + self.B[:, 0] * u


class NonlinearPlant:
    def __init__(self, vehicle: DmpcVehicle, T: float, mass_error: float = 0.0, substeps: int = 20):
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        self.vehicle, self.T, self.substeps = vehicle, T, substeps
        self.mass_estimate = vehicle.mass * (1.0 + mass_error)

    def _rhs(self, x, u):
        _, v, a = x
        c = self.vehicle.linearizing_throttle(u, v, a, mass_estimate=self.mass_estimate)  # eq. (7)
        return np.array([v, a, self.vehicle.jerk(v, a, c)])  # eqs. (5)-(6)

    def step(self, x: np.ndarray, u: float) -> np.ndarray:
        h = self.T / self.substeps
        x = np.asarray(x, float)
        for _ in range(self.substeps):
            k1 = self._rhs(x, u)
            k2 = self._rhs(x + h / 2 * k1, u)
            k3 = self._rhs(x + h / 2 * k2, u)
            k4 = self._rhs(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x
