"""Vehicle model of Yan et al. 2020, eqs. (1)-(10).

Nonlinear longitudinal dynamics (1)-(6) on a level road (Assumption 1): engine force with
time constant varsigma_i and throttle c_i,

    p' = v,   v' = a,
    a' = f_i(v, a) + g_i c_i,
    f_i = -(1/varsigma_i) (a + rho A_i c_di v^2 / (2 m_i) + c_r g) - rho A_i c_di v a / m_i,
    g_i = 1 / (varsigma_i m_i),

and the exact feedback linearization (7)

    c_i = u_i m_i + rho A_i c_di v^2 / 2 + c_r m_i g + varsigma_i rho A_i c_di v a,

which turns it into (8): a' = -a / varsigma_i + u / varsigma_i (the equations themselves are
in :mod:`platoonlab.vehicles.nonlinear`, which the platoon's nonlinear dynamics integrate).
Discretized with period T as printed in (9)-(10) (forward Euler): A_i = [[1, T, 0], [0, 1, T], [0, 0, 1 - T/varsigma_i]],
B_i = [0, 0, T/varsigma_i]^T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...vehicles import nonlinear
from ...vehicles.nonlinear import AIR_DENSITY, GRAVITY  # noqa: F401 (re-exported)


@dataclass(frozen=True)
class DmpcVehicle:
    varsigma: float  # engine time constant [s]
    mass: float = 1500.0  # [kg]
    area: float = 2.2  # frontal area A_i [m^2]
    drag: float = 0.35  # c_di [-]
    rolling: float = 0.01  # c_r [-]

    def linearizing_throttle(self, u, v, a, mass_estimate: float | None = None):
        """Eq. (7): the throttle that makes a' = (u - a)/varsigma; ``mass_estimate`` models a
        wrong mass in the controller (model mismatch)."""
        m = self.mass if mass_estimate is None else mass_estimate
        return nonlinear.linearizing_throttle(u, v, a, m, AIR_DENSITY * self.area * self.drag, self.rolling,
                                              self.varsigma)

    def jerk(self, v, a, throttle):
        """Eqs. (5)-(6): a' of the nonlinear plant under a throttle c_i."""
        return nonlinear.jerk(v, a, throttle, self.mass, AIR_DENSITY * self.area * self.drag, self.rolling,
                              self.varsigma)

    def discrete(self, T: float):
        """(A_i, B_i) of eqs. (9)-(10)."""
        A = np.array([[1.0, T, 0.0], [0.0, 1.0, T], [0.0, 0.0, 1.0 - T / self.varsigma]])
        B = np.array([[0.0], [0.0], [T / self.varsigma]])
        return A, B
