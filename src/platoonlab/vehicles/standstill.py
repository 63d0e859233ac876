"""Standstill within a zero-order-hold step: a braking vehicle stops, it does not reverse.

Over one step of length dt with the command u held (the lag model of
:mod:`platoonlab.vehicles.dynamics`, T the lag, e(t) = exp(-t/T)):

    a(t) = u + (a - u) e(t)
    v(t) = v + t u + T (1 - e(t)) (a - u)
    r(t) = r + t v + T (t - T (1 - e(t))) a + (t^2/2 - T t + T^2 (1 - e(t))) u

A vehicle moving forward (v >= 0) whose v(t) reaches 0 at t* in the step stops there:
r = r(t*), v = 0 and a = 0 (the model's a is the vehicle's acceleration, v' = a, and a
vehicle held at rest by its brakes does not accelerate). From t* on, a command u <= 0
keeps it at rest; a command u > 0 drives it off again from (v, a) = (0, 0) over the
rest of the step, h = dt - t* (the ZOH from rest):

    a+ = (1 - e(h)) u,  v+ = (h - T (1 - e(h))) u,  r+ = r(t*) + (h^2/2 - T h + T^2 (1 - e(h))) u

t* is the first root of v(t) on (0, dt]. a(t) is monotone, so v has at most one extremum,
at t_m = T ln(1 - a/u) where a(t_m) = 0 (only when a and u have opposite signs):
v is monotone on [lo, hi] with lo = t_m if v first rises (a > 0 > u), hi = t_m if it
first falls (a < 0 < u), otherwise [0, dt]; a root exists iff v(hi) < 0, and it is found
by Newton's method safeguarded by bisection on that bracket (to a few ulps of dt).

One function of plain floats and ``math`` (no calls to other Python functions, so that
Numba can compile it as it is): the numpy engine calls it for the few vehicles
that stop in a step, the compiled engine compiles the very same source (same operations,
same libm), so both give the same bits. docs/model.md, "Standstill".
"""

from __future__ import annotations

import math


def zoh_standstill(r, v, a, u, lag, dt, r_lin, v_lin, a_lin):
    """(r+, v+, a+, t*) of one step from (r, v, a) under u held [m, m/s, m/s^2], with the
    stop handled: t* [s] the time in the step at which the vehicle stopped, or -1.0 and the
    plain ZOH step (r_lin, v_lin, a_lin) when it does not stop."""
    if v < 0.0:  # already reversing (only from an initial state): not a stop
        return r_lin, v_lin, a_lin, -1.0
    if v == 0.0 and a <= 0.0 and u <= 0.0:  # at rest and held there
        return r, 0.0, 0.0, 0.0
    lo, hi = 0.0, dt
    if (a < 0.0 < u) or (u < 0.0 < a):
        t_m = lag * math.log1p(-a / u)
        if a < 0.0:
            hi = min(t_m, dt)  # falls, then rises
        else:
            lo = min(t_m, dt)  # rises, then falls
    if v + hi * u + lag * (-math.expm1(-hi / lag)) * (a - u) >= 0.0:  # v(hi)
        return r_lin, v_lin, a_lin, -1.0
    t = 0.0  # v(lo) = 0 with v falling on [lo, hi]: at rest from the start of the step
    if v > 0.0 or lo > 0.0:
        t = hi
        for _ in range(200):
            f = v + t * u + lag * (-math.expm1(-t / lag)) * (a - u)  # v(t)
            if f >= 0.0:
                lo = t
            else:
                hi = t
            slope = u + (a - u) * math.exp(-t / lag)  # v'(t) = a(t) < 0 on the bracket
            nxt = 0.5 * (lo + hi)
            if slope < 0.0:
                newton = t - f / slope
                if lo <= newton <= hi:
                    nxt = newton
            done = abs(nxt - t) <= 4e-16 * dt or hi - lo <= 4e-16 * dt
            t = nxt
            if done:
                break
    om = -math.expm1(-t / lag)
    r_stop = r + t * v + lag * (t - lag * om) * a + (t * t / 2.0 - lag * t + lag * lag * om) * u
    h = dt - t
    if u > 0.0 and h > 0.0:
        om = -math.expm1(-h / lag)
        return r_stop + (h * h / 2.0 - lag * h + lag * lag * om) * u, max((h - lag * om) * u, 0.0), om * u, t
    return r_stop, 0.0, 0.0, t
