"""The vehicles' integrators, written once (:mod:`platoonlab.vehicles.dynamics` has the
equations and computes their coefficients): the leader's command, the actuator's
saturation (``command``) and one step of the integrator (``advance``).

Scalar Numba code for one run: the compiled tick inlines the parts (engine/compiled/loop.py);
the numpy integrators' ``command`` and ``step`` run the same parts over their runs through
:func:`command_runs` and :func:`advance_runs` (docs/engine.md, "Written once").

The integrator comes in one of two arguments, the other None: ``zoh`` (the exact
discretization) or ``lag`` (the forward-Euler lags: PLEXE's and Yan et al.'s). The loop
tests which is None, so Numba compiles only the integrator a scenario uses (the others
cost a second of first compilation).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..core.arrays import owned
from ..core.history import ACC, CTL, POS, SPD
from ..core.kernels import kernel, maximum, minimum, part
from .dynamics import ForwardEuler, PlexeEuler, make_integrator
from .standstill import zoh_standstill

# The stop within a ZOH step: the numpy engine's own function, compiled as it is.
standstill = kernel(zoh_standstill)

PLEXE_EULER, PLEXE_BALLISTIC, EULER = range(3)
LEADER_FLOOR = PlexeEuler.LEADER_FLOOR  # [m/s]

# What every integrator reads: lag_w (K+1, N) the disturbance T w plus actuator offsets
# (only read if disturbed).
Plant = namedtuple("Plant", "dt u_min u_max leader_u leader_gain lag_w disturbed")
# phi (N, 7): entries r_v, r_a, r_u, v_a, v_u, a_a, a_u of the ZOH transition; lag (N,) T;
# standstill: whether a stop within a step is handled exactly.
Zoh = namedtuple("Zoh", "phi lag standstill")
# kind PLEXE_EULER, PLEXE_BALLISTIC or EULER; the lag a' = alpha u + keep a (forward Euler:
# alpha = dt/T, keep = 1 - dt/T); floor_leader: column 0 is a platoon's leader (SUMO's speed floor).
Lag = namedtuple("Lag", "kind alpha keep floor_leader")


def pack(model, lag_w: np.ndarray) -> tuple[Plant, Zoh | None, Lag | None]:
    """(plant, zoh, lag), one of zoh and lag None."""
    integrator = make_integrator(model.integrator, model.vehicles, model.grid.dt)
    zoh, lag = integrator_arrays(integrator, model.vehicles.n)
    disturbed = bool(np.any(lag_w))
    plant = Plant(dt=float(model.grid.dt), u_min=owned(integrator.u_min), u_max=owned(integrator.u_max),
                  leader_u=owned(model.leader_accel + model.leader_gain * model.leader_speed),
                  leader_gain=float(model.leader_gain),
                  lag_w=owned(lag_w if disturbed else np.zeros((1, model.vehicles.n))), disturbed=disturbed)
    return plant, zoh, lag


def integrator_arrays(integrator, n: int) -> tuple[Zoh | None, Lag | None]:
    """(zoh, lag) of a numpy integrator of n vehicles, one of them None."""
    if isinstance(integrator, PlexeEuler):
        return None, Lag(PLEXE_BALLISTIC if integrator.ballistic else PLEXE_EULER,
                         owned(integrator.alpha * np.ones(n)), owned(integrator.keep * np.ones(n)),
                         bool(integrator.first_is_leader))
    if isinstance(integrator, ForwardEuler):
        return None, Lag(EULER, owned(integrator.gain * np.ones(n)), owned(integrator.keep * np.ones(n)), True)
    phi = integrator.phi
    return Zoh(owned(phi[:, [0, 0, 0, 1, 1, 2, 2], [1, 2, 3, 2, 3, 2, 3]]), owned(integrator.lag),
               bool(getattr(integrator, "standstill", False))), None


def bare_plant(integrator, n: int) -> Plant:
    """The Plant of a numpy integrator alone: its bounds and step, no leader law, no disturbance
    (the numpy engine adds T w into the command it hands over)."""
    full = lambda x: owned(np.broadcast_to(np.asarray(x, dtype=float), (n,)))  # noqa: E731
    return Plant(dt=float(integrator.dt), u_min=full(integrator.u_min), u_max=full(integrator.u_max),
                 leader_u=np.zeros(1), leader_gain=0.0, lag_w=np.zeros((1, n)), disturbed=False)


@part
def leader_command(plant, state, k, u):
    """u_0 = a_ref + k_v v_ref - k_v v_0."""
    u[0] = plant.leader_u[k] - plant.leader_gain * state[0, SPD]


@part
def clip(plant, u):
    """Every command (N,) of one run as the vehicle applies it: clipped to [u_min, u_max]."""
    for i in range(u.size):
        clip_one(plant, u, i)


@part
def clip_one(plant, u, i):
    u[i] = clipped(plant, u[i], i)


@part
def clipped(plant, x, i):
    """Command x of vehicle i clipped to [u_min_i, u_max_i] (nan stays nan)."""
    return minimum(maximum(x, plant.u_min[i]), plant.u_max[i])


@part
def lag_command(plant, lag, state, u):
    """Every command (N,) as the vehicle applies it: clipped (forward Euler) or SUMO's
    speed-planned one (PLEXE)."""
    if lag.kind == EULER:
        clip(plant, u)
        return
    dt = plant.dt
    for i in range(u.size):
        v = state[i, SPD]
        v_cf = maximum(v + dt * u[i], 0.0)
        if i == 0 and lag.floor_leader:
            v_cf = maximum(v_cf, LEADER_FLOOR)
        v_pos = minimum(v + dt * plant.u_max[i], v_cf)
        u[i] = (v_pos - v) / dt


@part
def drive(plant, k, u, i):
    """The command vehicle i's actuator follows over step k: u_i plus T w_i(k) and any offsets."""
    return u[i] + plant.lag_w[k, i] if plant.disturbed else u[i]


@part
def store(following, i, r_next, v_next, a_next, u_i):
    following[i, POS] = r_next
    following[i, SPD] = v_next
    following[i, ACC] = a_next
    following[i, CTL] = u_i


@part
def zoh_advance(plant, zoh, state, k, u, following):
    """following (N, 4) = the state of step k+1 from ``state`` (N, 4) under u held
    (ZeroOrderHold.step); the two may be the same array (a history one step deep)."""
    dt, c = plant.dt, zoh.phi
    for i in range(u.size):
        r, v, a, w = state[i, POS], state[i, SPD], state[i, ACC], drive(plant, k, u, i)
        r_next = r + c[i, 0] * v + c[i, 1] * a + c[i, 2] * w
        v_next = v + c[i, 3] * a + c[i, 4] * w
        a_next = c[i, 5] * a + c[i, 6] * w
        # A stop within the step, handled exactly (vehicles/standstill.py)
        if zoh.standstill and v >= 0.0 and (v_next < 0.0 or (a < 0.0 and a_next > 0.0 and v + a * dt < 0.0)):
            r_next, v_next, a_next, _ = standstill(r, v, a, w, zoh.lag[i], dt, r_next, v_next, a_next)
        store(following, i, r_next, v_next, a_next, u[i])


@part
def lag_advance(plant, lag, state, k, u, following):
    """zoh_advance for the forward-Euler lags."""
    dt = plant.dt
    if lag.kind == EULER:  # dynamics.ForwardEuler, Yan et al. 2020 eqs. (9)-(10)
        for i in range(u.size):
            r, v, a = state[i, POS], state[i, SPD], state[i, ACC]
            store(following, i, r + dt * v, v + dt * a, lag.keep[i] * a + lag.alpha[i] * drive(plant, k, u, i), u[i])
        return
    for i in range(u.size):  # dynamics.PlexeEuler: SUMO's CC vehicle update
        r, v, a = state[i, POS], state[i, SPD], state[i, ACC]
        engine = minimum(maximum(lag.alpha[i] * drive(plant, k, u, i) + lag.keep[i] * a, plant.u_min[i]),
                         plant.u_max[i])
        v_next = maximum(v + engine * dt, 0.0)
        if v_next < 1e-4 * dt:
            v_next = 0.0
        if lag.kind == PLEXE_BALLISTIC:
            r_next = r + (v + 0.5 * ((v_next - v) / dt) * dt) * dt
        else:
            r_next = r + v_next * dt
        store(following, i, r_next, v_next, (v_next - v) / dt, u[i])


@kernel
def command_runs(plant, lag, state, u):
    """The numpy integrators' ``command``: u (B, N) as every run's vehicles apply it, in
    place (clipped, or SUMO's speed-planned one with ``lag``; lag None: clipped)."""
    for b in range(u.shape[0]):
        if lag is None:
            clip(plant, u[b])
        else:
            lag_command(plant, lag, state[b], u[b])


@kernel
def advance_runs(plant, zoh, lag, state, following):
    """The numpy integrators' ``step``: following (B, N, 4) from state (B, N, 4) [r, v, a,
    u] with u the command held over the step; one of zoh and lag None."""
    for b in range(state.shape[0]):
        u = state[b, :, CTL]
        if zoh is not None:
            zoh_advance(plant, zoh, state[b], 0, u, following[b])
        if lag is not None:
            lag_advance(plant, lag, state[b], 0, u, following[b])
