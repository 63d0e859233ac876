"""Kernels of the vehicles (:mod:`platoonlab.vehicles.dynamics`): the leader's command,
the actuator's saturation (``command``) and one step of the integrator (``advance``).

Coefficients come from the numpy integrators themselves (their ``phi``, ``alpha``), so
both engines multiply by the very same numbers.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ...vehicles.dynamics import ForwardEuler, PlexeEuler, make_integrator
from ...vehicles.standstill import zoh_standstill
from ..history import ACC, CTL, POS, SPD
from ._arrays import owned
from ._jit import kernel, part, maximum, minimum

# The stop within a ZOH step: the numpy engine's own function, compiled as it is.
standstill = kernel(zoh_standstill)

ZOH, PLEXE_EULER, PLEXE_BALLISTIC, EULER = range(4)
LEADER_FLOOR = PlexeEuler.LEADER_FLOOR  # [m/s]

# zoh (N, 7): phi entries r_v, r_a, r_u, v_a, v_u, a_a, a_u; lag (N,) T; alpha, keep (N,): PLEXE's lag
# (forward Euler: alpha = dt/T, keep = 1 - dt/T);
# lag_w (K+1, N) the disturbance T w plus actuator offsets (only read if disturbed).
Plant = namedtuple("Plant", "kind dt zoh lag standstill alpha keep u_min u_max leader_u leader_gain lag_w disturbed")


def pack(model, lag_w: np.ndarray) -> Plant:
    integrator = make_integrator(model.integrator, model.vehicles, model.grid.dt)
    n = model.vehicles.n
    zoh, alpha, keep, lag = np.zeros((n, 7)), np.zeros(n), np.zeros(n), np.ones(n)
    if isinstance(integrator, PlexeEuler):
        kind = PLEXE_BALLISTIC if integrator.ballistic else PLEXE_EULER
        alpha[:], keep[:] = integrator.alpha, integrator.keep
    elif isinstance(integrator, ForwardEuler):
        kind = EULER
        alpha[:], keep[:] = integrator.gain, integrator.keep
    else:
        kind = ZOH
        phi = integrator.phi
        lag = integrator.lag
        zoh = phi[:, [0, 0, 0, 1, 1, 2, 2], [1, 2, 3, 2, 3, 2, 3]]  # r_v, r_a, r_u, v_a, v_u, a_a, a_u
    disturbed = bool(np.any(lag_w))
    f64 = lambda x: owned(x)  # noqa: E731
    return Plant(kind=kind, dt=float(model.grid.dt), zoh=f64(zoh), lag=f64(lag),
                 standstill=bool(getattr(integrator, "standstill", False)), alpha=f64(alpha), keep=f64(keep),
                 u_min=f64(integrator.u_min), u_max=f64(integrator.u_max),
                 leader_u=f64(model.leader_accel + model.leader_gain * model.leader_speed),
                 leader_gain=float(model.leader_gain),
                 lag_w=f64(lag_w if disturbed else np.zeros((1, n))), disturbed=disturbed)


@part
def command(plant, state, k, u):
    """Leader's command u_0 = a_ref + k_v v_ref - k_v v_0, then every command (N,) of one
    run as the vehicle applies it: clipped to [u_min, u_max] (zoh) or SUMO's speed-planned one.
    (The integrator's kind is tested once, outside the vehicles' loops: inside, the
    compiler kept the test per vehicle.)"""
    u[0] = plant.leader_u[k] - plant.leader_gain * state[0, SPD]
    dt = plant.dt
    if plant.kind == ZOH or plant.kind == EULER:
        for i in range(u.size):
            u[i] = minimum(maximum(u[i], plant.u_min[i]), plant.u_max[i])
        return
    for i in range(u.size):
        v = state[i, SPD]
        v_cf = maximum(v + dt * u[i], 0.0)
        if i == 0:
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
def zoh_steps(plant, state, k, u, following, stops):
    """ZeroOrderHold.step for every vehicle; ``stops`` (a constant where inlined): the exact
    stop within a step (vehicles/standstill.py)."""
    dt, c = plant.dt, plant.zoh
    for i in range(u.size):
        r, v, a, w = state[i, POS], state[i, SPD], state[i, ACC], drive(plant, k, u, i)
        r_next = r + c[i, 0] * v + c[i, 1] * a + c[i, 2] * w
        v_next = v + c[i, 3] * a + c[i, 4] * w
        a_next = c[i, 5] * a + c[i, 6] * w
        if stops and v >= 0.0 and (v_next < 0.0 or (a < 0.0 and a_next > 0.0 and v + a * dt < 0.0)):
            r_next, v_next, a_next, _ = standstill(r, v, a, w, plant.lag[i], dt, r_next, v_next, a_next)
        store(following, i, r_next, v_next, a_next, u[i])


@part
def advance(plant, state, k, u, following):
    """following (N, 4) = the state of step k+1 from ``state`` (N, 4) under u held; the
    two may be the same array (a history one step deep)."""
    dt = plant.dt
    if plant.kind == ZOH:
        # Two copies of the loop, with the stop test and without, so that neither
        # tests the flag for every vehicle.
        if plant.standstill:
            zoh_steps(plant, state, k, u, following, True)
        else:
            zoh_steps(plant, state, k, u, following, False)
    elif plant.kind == EULER:  # dynamics.ForwardEuler, Yan et al. 2020 eqs. (9)-(10)
        for i in range(u.size):
            r, v, a = state[i, POS], state[i, SPD], state[i, ACC]
            store(following, i, r + dt * v, v + dt * a, plant.keep[i] * a + plant.alpha[i] * drive(plant, k, u, i),
                  u[i])
    else:
        for i in range(u.size):
            r, v, a = state[i, POS], state[i, SPD], state[i, ACC]
            engine = minimum(maximum(plant.alpha[i] * drive(plant, k, u, i) + plant.keep[i] * a, plant.u_min[i]),
                             plant.u_max[i])
            v_next = maximum(v + engine * dt, 0.0)
            if v_next < 1e-4 * dt:
                v_next = 0.0
            if plant.kind == PLEXE_BALLISTIC:
                r_next = r + (v + 0.5 * ((v_next - v) / dt) * dt) * dt
            else:
                r_next = r + v_next * dt
            store(following, i, r_next, v_next, (v_next - v) / dt, u[i])
