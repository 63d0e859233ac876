"""Nonlinear longitudinal vehicle under feedback linearization (Yan et al. 2020, eqs. 1-8).

On a level road (Assumption 1) with engine time constant varsigma_i, mass m_i, frontal
area A_i, drag coefficient c_di and rolling coefficient c_r (docs/dmpc.md):

    p' = v,   v' = a,   a' = f_i(v, a) + g_i c_i                                   (5)
    f_i = -(a + rho A_i c_di v^2 / (2 m_i) + c_r g) / varsigma_i - rho A_i c_di v a / m_i
    g_i = 1 / (varsigma_i m_i)                                                     (6)

The vehicle's low-level loop turns the commanded acceleration u into the throttle (7),

    c_i = u m^_i + rho A_i c_di v^2 / 2 + c_r m^_i g + varsigma_i rho A_i c_di v a,

evaluated continuously from the measured (v, a) while u is held over the step, with the
mass estimate m^_i = (1 + mass_error_i) m_i. With the exact mass this is the linear lag
a' = (u - a) / varsigma_i (8); a mass error leaves a' = ((1 + d) u - a + d c_r g) / varsigma_i.
Integrated by classical RK4 with ``substeps`` steps per simulation step, vectorized over
runs and vehicles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import _Integrator

GRAVITY = 9.81  # g [m/s^2]
AIR_DENSITY = 1.2  # rho [kg/m^3]


def linearizing_throttle(u, v, a, mass_estimate, drag_coef, rolling, varsigma):
    """Eq. (7): c = u m^ + rho A c_d v^2 / 2 + c_r m^ g + varsigma rho A c_d v a (drag_coef = rho A c_d)."""
    return u * mass_estimate + drag_coef * v * v / 2 + rolling * mass_estimate * GRAVITY + varsigma * drag_coef * v * a


def jerk(v, a, throttle, mass, drag_coef, rolling, varsigma):
    """Eqs. (5)-(6): a' = f(v, a) + g c."""
    f = -(a + drag_coef * v * v / (2 * mass) + rolling * GRAVITY) / varsigma - drag_coef * v * a / mass
    return f + throttle / (varsigma * mass)


@dataclass(frozen=True)
class BodyParams:
    """Per-vehicle parameters (N,) of eqs. (1)-(7), leader first."""

    mass: np.ndarray  # m_i [kg]
    area: np.ndarray  # A_i [m^2]
    drag: np.ndarray  # c_di [-]
    rolling: np.ndarray  # c_r [-]
    mass_error: np.ndarray  # relative error of the mass estimate in (7) [-]
    substeps: int = 20  # RK4 steps per simulation step


class NonlinearLongitudinal(_Integrator):
    """Eqs. (5)-(7) under a held command, RK4; saturation as the zero-order hold's."""

    name = "rk4"
    kernel_steps = False  # its own step, below (the saturation is the kernels' clip)

    def __init__(self, lag: np.ndarray, body: BodyParams, dt: float, u_min: np.ndarray, u_max: np.ndarray):
        if body.substeps < 1:
            raise ValueError("substeps must be >= 1")
        self.varsigma = np.asarray(lag, dtype=float)
        self.mass = np.asarray(body.mass, dtype=float)
        self.mass_estimate = self.mass * (1.0 + np.asarray(body.mass_error, dtype=float))
        self.drag_coef = AIR_DENSITY * np.asarray(body.area, float) * np.asarray(body.drag, float)  # rho A c_d
        self.rolling = np.asarray(body.rolling, dtype=float)
        self.substeps, self.dt = body.substeps, dt
        self.u_min, self.u_max = u_min, u_max

    def jerk(self, v: np.ndarray, a: np.ndarray, u: np.ndarray) -> np.ndarray:
        """a' of (5)-(6) under the linearizing throttle (7)."""
        c = linearizing_throttle(u, v, a, self.mass_estimate, self.drag_coef, self.rolling, self.varsigma)
        return jerk(v, a, c, self.mass, self.drag_coef, self.rolling, self.varsigma)

    def step(self, state: np.ndarray) -> np.ndarray:
        """Next (B, N, 3) state from [p, v, a, u] with u held over dt."""
        h = self.dt / self.substeps
        u = state[..., 3]
        p, v, a = state[..., 0].copy(), state[..., 1].copy(), state[..., 2].copy()
        for _ in range(self.substeps):
            k1v, k1a = a, self.jerk(v, a, u)
            k2v, k2a = a + h / 2 * k1a, self.jerk(v + h / 2 * k1v, a + h / 2 * k1a, u)
            k3v, k3a = a + h / 2 * k2a, self.jerk(v + h / 2 * k2v, a + h / 2 * k2a, u)
            k4v, k4a = a + h * k3a, self.jerk(v + h * k3v, a + h * k3a, u)
            p = p + h / 6 * (v + 2 * (v + h / 2 * k1v) + 2 * (v + h / 2 * k2v) + (v + h * k3v))
            v, a = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v), a + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        return np.stack([p, v, a], axis=-1)
