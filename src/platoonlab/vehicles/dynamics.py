"""Third-order longitudinal model and its discretizations.

Petrillo 2018 (seed, "Autonomous Vehicles Platoon"), with per-vehicle engine lag T_i:

    r_i' = v_i,   v_i' = a_i,   a_i' = (u_i - a_i) / T_i + w_i

where w_i is the external disturbance on the acceleration channel (E = [0 0 1]^T in the
seed's "Robustness w.r.t. External Disturbances"). Writing u_eff = u + T w, the input
enters only through B = [0 0 1/T]^T, so both integrators below take u_eff.

The leader has the same model; its command comes from the leader profile
(:mod:`platoonlab.vehicles.profiles`), which is the seed's a_0' = -a_0 / T plus a command.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VehicleParams:
    """Per-vehicle parameters, each shape (N,) with index 0 = leader.

    lag: engine time constant T_i [s]; length: vehicle length [m];
    u_min, u_max: actuator saturation of the acceleration command [m/s^2].
    """

    lag: np.ndarray
    length: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray

    @property
    def n(self) -> int:
        return int(self.lag.shape[0])


class ZeroOrderHold:
    """Exact discretization of the lag model with the input held over each step.

    With e = exp(-dt/T) the solution of the model over one step is, in closed form,

        a+ = e a + (1 - e) u
        v+ = v + T (1 - e) a + (dt - T (1 - e)) u
        r+ = r + dt v + T (dt - T (1 - e)) a + (dt^2/2 - T dt + T^2 (1 - e)) u

    (tests compare it with the matrix exponential of the augmented system), applied as one
    (3 x 4) matrix per vehicle to the stacked state [r, v, a, u]: a stack of B*N small
    products, each computed alike whatever B is, so a batch of runs equals the same runs
    one by one, bit for bit (a single (B, 4) x (4, 3) BLAS product would round
    differently for different B).
    """

    name = "zoh"

    def __init__(self, lag: np.ndarray, dt: float):
        lag = np.asarray(lag, dtype=float)
        one_minus_e = -np.expm1(-dt / lag)
        phi = np.zeros((lag.size, 3, 4))
        phi[:, 0, 0] = phi[:, 1, 1] = 1.0
        phi[:, 0, 1] = dt
        phi[:, 0, 2] = lag * (dt - lag * one_minus_e)
        phi[:, 0, 3] = dt * dt / 2.0 - lag * dt + lag * lag * one_minus_e
        phi[:, 1, 2] = lag * one_minus_e
        phi[:, 1, 3] = dt - lag * one_minus_e
        phi[:, 2, 2] = 1.0 - one_minus_e
        phi[:, 2, 3] = one_minus_e
        self.phi = phi
        self.dt = dt

    def step(self, state: np.ndarray) -> np.ndarray:
        """Next (B, N, 3) kinematic state from the (B, N, 4) state [r, v, a, u], u held [m/s^2]."""
        return (self.phi @ state[..., None])[..., 0]


class PlexeEuler:
    """The integration SUMO's CC model (PLEXE) applies each step.

    The engine is the discrete first-order lag a+ = a + dt/(T + dt) (u - a); the speed
    integrates the new acceleration, v+ = max(0, v + dt a+) (SUMO forbids reversing);
    the position is updated with the new speed (SUMO's default Euler, r+ = r + dt v+) or,
    when ``ballistic``, with the mean speed r+ = r + dt (v + v+)/2.
    """

    def __init__(self, lag: np.ndarray, dt: float, ballistic: bool = False):
        lag = np.asarray(lag, dtype=float)
        self.alpha = dt / (lag + dt)
        self.dt = dt
        self.ballistic = ballistic
        self.name = "plexe-ballistic" if ballistic else "plexe-euler"

    def step(self, state: np.ndarray) -> np.ndarray:
        r, v, a, u = state[..., 0], state[..., 1], state[..., 2], state[..., 3]
        out = np.empty(state.shape[:-1] + (3,))
        a_next = out[..., 2]
        np.add(a, self.alpha * (u - a), out=a_next)
        v_next = out[..., 1]
        np.maximum(v + self.dt * a_next, 0.0, out=v_next)
        if self.ballistic:
            out[..., 0] = r + self.dt * 0.5 * (v + v_next)
        else:
            out[..., 0] = r + self.dt * v_next
        return out


INTEGRATORS = ("zoh", "plexe-euler", "plexe-ballistic")


def make_integrator(name: str, lag: np.ndarray, dt: float):
    if name == "zoh":
        return ZeroOrderHold(lag, dt)
    if name == "plexe-euler":
        return PlexeEuler(lag, dt, ballistic=False)
    if name == "plexe-ballistic":
        return PlexeEuler(lag, dt, ballistic=True)
    raise ValueError(f"unknown integrator {name!r}; expected one of {INTEGRATORS}")
