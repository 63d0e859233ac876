"""The predictive detector's update of one link, written once (its equations are in
:mod:`platoonlab.control.predictive_detection`; docs/attacks.md, "Predictive detection").

Scalar code that Numba compiles: the resilient law's kernel (:mod:`.resilient_kernels`)
calls :func:`detect` in place of Algorithm 1, on both engines. Without Numba the same
functions run as Python.

Every expression keeps the operand order of the numpy statement it was written from
(``r + v h + a T g2 + u g3`` is ``((r + v h) + (a T) g2) + u g3``), so that both engines,
and the golden numbers recorded from that statement, agree to the last bit.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..core.kernels import kernel, part

# State of every run, run first: last (B, E, 4) the last beacon's claim (r, v, a, u);
# last_gen (B, E) its generation time [s] (nan: none yet); offset (B, E, 3) o, the
# accumulated excess of the innovations (r, v, a). Settings: lag (E,) the sender's engine
# lag T [s]; tolerance (3,) tol_r [m], tol_v [m/s], tol_a [m/s^2]; command_change D0
# [m/s^2], command_rate J [m/s^3], readmit_score [-], readmit_after [s]; resolution [s]:
# generation times closer than this are the same beacon.
Predictive = namedtuple("Predictive", "last last_gen offset lag tolerance command_change command_rate "
                                      "readmit_score readmit_after resolution")


@kernel
def of_run(p, b):
    return Predictive(p.last[b], p.last_gen[b], p.offset[b], p.lag, p.tolerance, p.command_change, p.command_rate,
                      p.readmit_score, p.readmit_after, p.resolution)


@kernel
def gap_terms(h, lag):
    """e^{-h/T}, g1 = 1 - e^{-h/T}, g2 = h - T g1, g3 = h^2/2 - T h + T^2 g1 for a gap h [s]
    and a lag T [s]."""
    g1 = -np.expm1(-h / lag)
    return 1.0 - g1, g1, h - lag * g1, 0.5 * h * h - lag * h + lag * lag * g1


@kernel
def _clip(x, low, high):
    """np.clip(x, low, high) of floats: min(max(x, low), high), nan if any is nan."""
    if x != x or low != low or high != high:
        return np.nan
    return min(max(x, low), high)


@kernel
def _nan_max(a, b):
    """np.maximum(a, b) of floats: nan if either is nan."""
    return a if (a >= b or a != a) else b


@kernel
def innovation(claim, last, h, lag, p, f):
    """Field f (0 r, 1 v, 2 a) of the innovation nu of the beacon ``claim`` (4,) after the
    previous one ``last`` (4,), gap h [s], sender lag T [s]: (nu_f, centre_f, bound_f), the
    innovation and its honest interval centre_f +- bound_f."""
    decay, g1, g2, g3 = gap_terms(h, lag)
    r, v, a, u = last[0], last[1], last[2], last[3]
    if f == 0:
        g, predicted = g3, r + v * h + a * lag * g2 + u * g3
    elif f == 1:
        g, predicted = g2, v + a * lag * g1 + u * g2
    else:
        g, predicted = g1, a * decay + u * g1
    du = claim[3] - u
    allow = p.command_change + p.command_rate * h
    centre = 0.5 * du * g
    bound = 0.5 * abs(du) * g + allow * g + p.tolerance[f]
    return claim[f] - predicted, centre, bound


@kernel
def implied_command_change(claim, last, h, lag, p):
    """The smallest D that makes a beacon consistent without tolerances: the max over the
    fields of (|nu_f - centre_f| - |du| g_f / 2) / g_f [m/s^2] (the calibration of D0 and
    J, benchmarks/detection.py)."""
    du = claim[3] - last[3]
    _, g1, g2, g3 = gap_terms(h, lag)
    worst = -np.inf
    for f in range(3):
        g = g3 if f == 0 else (g2 if f == 1 else g1)
        nu, centre, _ = innovation(claim, last, h, lag, p, f)
        worst = _nan_max(worst, (abs(nu - centre) - 0.5 * abs(du) * g) / g)
    return worst


@kernel
def is_new(gen, last_gen, resolution):
    """A beacon generated at ``gen`` [s] is newer than the last one seen (False before the
    first one: last_gen nan)."""
    return gen > last_gen + resolution


@part
def detect(flagged, first_flag, epsilon, calm, can_flag, p, claim, age, t):
    """One step of one run: every link e whose freshest beacon ``claim[e]`` (E, 4), of age
    ``age[e]`` [s] at time t [s], is newer than the last one seen updates its offset, score
    epsilon[e], flag (flagged, first_flag: (E,)) and re-admission clock calm[e]; p: this
    run's :class:`Predictive`; can_flag (E,): the links that may be flagged."""
    for e in range(age.size):
        gen = t - age[e]
        last, offset = p.last[e], p.offset[e]
        if np.isnan(p.last_gen[e]):  # the first beacon: nothing to predict from
            for f in range(4):
                last[f] = claim[e, f]
            p.last_gen[e] = gen
        if not is_new(gen, p.last_gen[e], p.resolution):
            continue
        h = gen - p.last_gen[e]
        lag = p.lag[e]
        score = -np.inf
        for f in range(3):
            nu, centre, bound = innovation(claim[e], last, h, lag, p, f)
            excess = nu - _clip(nu, centre - bound, centre + bound)  # 0 for a consistent beacon
            offset[f] = offset[f] + excess
            score = _nan_max(score, abs(offset[f]) / bound)
        was = flagged[e]
        raise_flag = score > 1.0 and can_flag[e] and not was
        now = was or raise_flag
        if raise_flag and np.isnan(first_flag[e]):
            first_flag[e] = t
        clock = calm[e] + h if (now and score < p.readmit_score) else 0.0
        back = now and clock >= p.readmit_after
        epsilon[e] = score
        flagged[e] = now and not back
        calm[e] = 0.0 if back else clock
        for f in range(4):
            last[f] = claim[e, f]
        p.last_gen[e] = gen


@kernel
def implied_changes(can_flag, p, claim, age, t, h, implied):
    """For the calibration of D0 and J (benchmarks/detection.py), before :func:`detect`
    sees the same arrays: h[b, e] [s] the gap and implied[b, e] [m/s^2] the
    :func:`implied_command_change` of each new beacon on a link that may be flagged, nan
    elsewhere."""
    for b in range(age.shape[0]):
        q = of_run(p, b)
        for e in range(age.shape[1]):
            gen = t - age[b, e]
            h[b, e] = implied[b, e] = np.nan
            if can_flag[e] and is_new(gen, q.last_gen[e], q.resolution):
                h[b, e] = gen - q.last_gen[e]
                implied[b, e] = implied_command_change(claim[b, e], q.last[e], h[b, e], q.lag[e], q)
