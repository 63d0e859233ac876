"""Third-order longitudinal model and its discretizations.

Petrillo 2018 (seed, "Autonomous Vehicles Platoon"), with per-vehicle engine lag T_i:

    r_i' = v_i,   v_i' = a_i,   a_i' = (u_i - a_i) / T_i + w_i

where w_i is the external disturbance on the acceleration channel (E = [0 0 1]^T in the
seed's "Robustness w.r.t. External Disturbances"). Writing u_eff = u + T w, the input
enters only through B = [0 0 1/T]^T, so every integrator below takes u_eff. The
nonlinear longitudinal model of Yan et al. 2020 (integrator ``rk4``) is in
:mod:`platoonlab.vehicles.nonlinear`.

Each integrator has two parts: ``command`` turns the controller's u into the command the
vehicle actuates and records (the saturation, in the integrator's own order), and
``step`` advances the state under it. Both are written once, as the scalar kernels of
:mod:`.plant_kernels` that the compiled tick inlines and the numpy integrators here run
over their runs; the classes compute the coefficients (phi, alpha) they use.

The leader has the same model; its command comes from the leader profile
(:mod:`platoonlab.vehicles.profiles`), which is the seed's a_0' = -a_0 / T plus a command.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.jitable import FirstTypes, kernel_module

if TYPE_CHECKING:
    from .nonlinear import BodyParams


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
    body: "BodyParams | None" = None  # the nonlinear longitudinal model's parameters (integrator "rk4")

    @property
    def n(self) -> int:
        return int(self.lag.shape[0])


class _Integrator:
    """``advance``: the next (B, N, 3) state from the state of step k and its commands.

    u_raw is the controller's output, u_cmd what ``command`` made of it; lag_w the
    disturbance term T w (or None). Native integrators integrate u_cmd + T w; a plant
    that applies its own command path (SUMO) takes u_raw.
    """

    _drive: np.ndarray | None = None
    _arrays: tuple | None = None

    def kernel_arrays(self) -> tuple:
        """(plant, zoh, lag) of vehicles.plant_kernels for this integrator (made once)."""
        if self._arrays is None:
            kernels = plant_kernels()
            n = np.size(self.u_min)
            zoh, lag = kernels.integrator_arrays(self, n) if self.kernel_steps else (None, None)
            self._arrays = (kernels.bare_plant(self, n), zoh, lag)
            self._command_runs = FirstTypes(kernels.command_runs)
            self._advance_runs = FirstTypes(kernels.advance_runs)
        return self._arrays

    #: Whether ``step`` is the kernels' (rk4 steps in numpy: it has no kernel).
    kernel_steps = True

    def command(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The actuator's saturation: u clipped to [u_min, u_max] (in place)."""
        plant, _, _ = self.kernel_arrays()
        return _in_place(u, lambda out: self._command_runs(plant, None, _runs_first(state), out))

    def step(self, state: np.ndarray) -> np.ndarray:
        """Next (..., N, 3) kinematic state from the (..., N, 4) state [r, v, a, u], u held [m/s^2]."""
        arrays = self.kernel_arrays()
        return self._kernel_step(state, self._advance_runs, *arrays)

    @staticmethod
    def _kernel_step(state: np.ndarray, advance_runs, plant, zoh, lag) -> np.ndarray:
        runs = _runs_first(state)
        following = np.empty_like(runs)
        advance_runs(plant, zoh, lag, runs, following)
        return following.reshape(state.shape)[..., :3]

    def advance(self, state: np.ndarray, u_raw: np.ndarray, u_cmd: np.ndarray, lag_w) -> np.ndarray:
        if self._drive is None or self._drive.shape != state.shape:
            self._drive = np.empty_like(state)
        drive = self._drive
        drive[..., :3] = state[..., :3]
        drive[..., 3] = u_cmd if lag_w is None else u_cmd + lag_w
        return self.step(drive)


class ZeroOrderHold(_Integrator):
    """Exact discretization of the lag model with the input held over each step.

    With e = exp(-dt/T) the solution of the model over one step is, in closed form,

        a+ = e a + (1 - e) u
        v+ = v + T (1 - e) a + (dt - T (1 - e)) u
        r+ = r + dt v + T (dt - T (1 - e)) a + (dt^2/2 - T dt + T^2 (1 - e)) u

    (tests compare it with the matrix exponential of the augmented system): the (3 x 4)
    matrix ``phi`` of each vehicle applied to [r, v, a, u], written out term by term in
    the order above so that the rounding is defined (the same for every batch size, and
    the same in the compiled engine; a BLAS product leaves the order, and fused
    multiply-adds, to the library).

    A vehicle does not reverse: where the speed of a vehicle moving forward would reach 0
    within the step (v+ < 0, or a dip below 0 and back: a < 0 < a+ with v + a dt < 0, the
    only case in which v can dip, as v(t) >= v + a t there), the step is redone exactly
    with the stop at its time t* in the step (:mod:`platoonlab.vehicles.standstill`):
    stopped at r(t*) with v = a = 0, driven off again from rest if u > 0.
    ``linear_step`` is the plain map above, without the stop; ``standstill=False``
    (integrator ``zoh-linear``) steps by it alone: the linear loop, whose delay margins
    the analysis measures (a stop, like saturation, would bound a growing oscillation).
    """

    def __init__(self, lag: np.ndarray, dt: float, u_min: np.ndarray | None = None,
                 u_max: np.ndarray | None = None, standstill: bool = True):
        lag = np.asarray(lag, dtype=float)
        self.standstill = standstill
        self.name = "zoh" if standstill else "zoh-linear"
        self.u_min = np.full(lag.size, -np.inf) if u_min is None else u_min
        self.u_max = np.full(lag.size, np.inf) if u_max is None else u_max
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
        self.lag = lag

    def linear_step(self, state: np.ndarray) -> np.ndarray:
        """Next (..., N, 3) kinematic state from the (..., N, 4) state [r, v, a, u], u held
        [m/s^2], by the linear map alone (speeds may turn negative)."""
        plant, zoh, _ = self.kernel_arrays()
        return self._kernel_step(state, plant_kernels().advance_runs, plant, zoh._replace(standstill=False), None)


class ForwardEuler(_Integrator):
    """Forward Euler of the lag model with step dt, the discretization Yan et al. 2020
    print as eqs. (9)-(10) (docs/dmpc.md) with T = dt:

        r+ = r + dt v
        v+ = v + dt a
        a+ = (1 - dt/T) a + (dt/T) u

    written as the rows of A_i, B_i of (10), so that a DMPC predicting with that model and
    step dt reproduces the plant to the last bit. Saturation as the zero-order hold's.
    """

    name = "euler"

    def __init__(self, lag: np.ndarray, dt: float, u_min: np.ndarray, u_max: np.ndarray):
        lag = np.asarray(lag, dtype=float)
        self.keep = 1.0 - dt / lag  # A_i[2, 2] of (10)
        self.gain = dt / lag  # B_i[2] of (10)
        self.dt = dt
        self.u_min, self.u_max = u_min, u_max


class PlexeEuler(_Integrator):
    """The vehicle update of SUMO's CC model (PLEXE), step for step as SUMO 1.28 does it.

    Command (``command``): the controller's u becomes the speed SUMO plans,
    v_cf = max(0, v + dt u), capped by the vehicle type's acceleration,
    v_pos = min(v + dt u_max, v_cf); the leader, which SUMO drives on the last edge of
    its route, is floored at 1 mm/s there (a stopped SUMO leader creeps). The command
    the vehicle records, and its neighbours and PLOEG read, is u = (v_pos - v)/dt: bounded
    above by u_max and below only by -v/dt.

    Engine and motion (``step``): a+ = clip(alpha u + (1 - alpha) a, u_min, u_max) with
    alpha = dt/(T + dt) (SUMO's FirstOrderLagModel, clamped to the type's decel/accel);
    v+ = max(0, v + a+ dt), zeroed below 1e-4 dt; the acceleration kept is the realized
    (v+ - v)/dt; the position moves by v+ dt (Euler, SUMO's default) or by
    (v + (v+ - v)/2) dt (``ballistic``). The order of the floating-point operations is
    SUMO's, so trajectories agree with SUMO's to the last bit when inputs agree.
    """

    LEADER_FLOOR = 0.001  # [m/s] SUMO's NUMERICAL_EPS on the final edge of a route

    def __init__(self, lag: np.ndarray, dt: float, u_min: np.ndarray, u_max: np.ndarray, ballistic: bool = False,
                 first_is_leader: bool = True):
        """first_is_leader: column 0 is the platoon's leader (False for one follower's row
        alone, as a deployed vehicle integrates it)."""
        lag = np.asarray(lag, dtype=float)
        self.first_is_leader = first_is_leader
        self.alpha = dt / (lag + dt)
        self.keep = 1.0 - self.alpha
        self.dt = dt
        self.u_min, self.u_max = u_min, u_max
        self.ballistic = ballistic
        self.name = "plexe-ballistic" if ballistic else "plexe-euler"

    def command(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The speed-planned command (a new array)."""
        plant, _, lag = self.kernel_arrays()
        out = np.array(u, dtype=float, order="C", copy=True)
        self._command_runs(plant, lag, _runs_first(state), out)
        return out


def _runs_first(state: np.ndarray) -> np.ndarray:
    """A (..., N, 4) state as the kernels take it: (B, N, 4), C-ordered floats."""
    return np.ascontiguousarray(state, dtype=float).reshape((-1,) + state.shape[-2:])


def _in_place(u: np.ndarray, fill) -> np.ndarray:
    """fill(out) with out (B, N) C-ordered floats holding u, then u holds the result."""
    out = np.ascontiguousarray(u, dtype=float).reshape((-1, u.shape[-1]))
    fill(out)
    if not np.shares_memory(out, u):
        u[...] = out.reshape(u.shape)
    return u


def plant_kernels():
    """vehicles/plant_kernels.py, the integrators' one statement (imports Numba if present)."""
    return kernel_module("platoonlab.vehicles.plant_kernels")


INTEGRATORS = ("zoh", "zoh-linear", "euler", "plexe-euler", "plexe-ballistic", "rk4")


def make_integrator(name: str, vehicles: VehicleParams, dt: float):
    if name in ("zoh", "zoh-linear"):
        return ZeroOrderHold(vehicles.lag, dt, vehicles.u_min, vehicles.u_max, standstill=name == "zoh")
    if name == "euler":
        return ForwardEuler(vehicles.lag, dt, vehicles.u_min, vehicles.u_max)
    if name == "rk4":
        from .nonlinear import NonlinearLongitudinal

        if vehicles.body is None:
            raise ValueError("the rk4 integrator moves the nonlinear model: VehicleParams.body is required")
        return NonlinearLongitudinal(vehicles.lag, vehicles.body, dt, vehicles.u_min, vehicles.u_max)
    if name in ("plexe-euler", "plexe-ballistic"):
        return PlexeEuler(vehicles.lag, dt, vehicles.u_min, vehicles.u_max, ballistic=name == "plexe-ballistic")
    raise ValueError(f"unknown integrator {name!r}; expected one of {INTEGRATORS}")
