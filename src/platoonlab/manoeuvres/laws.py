"""The longitudinal laws a manoeuvre run selects from, per vehicle and step (docs/manoeuvres.md, "Laws").

The PLEXE formulas themselves exist once, in control/plexe_kernels.py (``cacc_value``,
``acc_value``, ``cruise_value``; docs/engine.md, "Written once"): the fixed platoon's
controllers apply them to fixed links, the kernels here to each (run, vehicle) of (B, N)
arrays, with the neighbour each vehicle's formation names.
"""

from __future__ import annotations

import numpy as np

from ..control.plexe_kernels import acc_value, cacc_value, cruise_value
from ..core.history import CTL, SPD
from ..core.kernels import kernel
from .setup import Laws


def cacc_gains(p: Laws) -> tuple[float, float, float, float, float]:
    """alpha1..alpha5 of Rajamani eq. 7.39 (docs/plexe.md)."""
    root = np.sqrt(p.xi * p.xi - 1.0)
    return tuple(float(a) for a in (1.0 - p.c1, p.c1, -(2.0 * p.xi - p.c1 * (p.xi + root)) * p.omega_n,
                                    -(p.xi + root) * p.omega_n * p.c1, -p.omega_n * p.omega_n))


# One loop per law over (B, N), the law's part inlined; out is made by the caller (the
# kernels allocate nothing: core/jit.py).

@kernel
def _cacc_each(alpha, spacing, gap, v, front, leader, out):
    for b in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[b, i] = cacc_value(alpha, front[CTL, b, i], leader[CTL, b, i], front[SPD, b, i], leader[SPD, b, i],
                                   v[b, i], spacing[b, i], gap[b, i])


@kernel
def _cruise_each(v, v_des, kp, decel, accel, out):
    for b in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[b, i] = cruise_value(v[b, i], v_des[b, i], kp, decel, accel)


@kernel
def _acc_each(gap, v, v_ahead, v_des, headway, lam, kp, decel, accel, out):
    for b in range(out.shape[0]):
        for i in range(out.shape[1]):
            u_cc = cruise_value(v[b, i], v_des[b, i], kp, decel, accel)
            h = headway[b, i]
            out[b, i] = acc_value(v[b, i], v_ahead[b, i], gap[b, i], h, h, lam, u_cc)


def _each(x, shape) -> np.ndarray:
    """x as a (B, N) float array: an array of that shape as it is, a scalar filled in. Not
    np.broadcast_to: Numba types a read-only array on its slow path, ~3 us an argument."""
    if isinstance(x, np.ndarray) and x.shape == shape and x.dtype == np.float64:
        return x
    return np.full(shape, x, dtype=float)


def cacc(alpha, spacing, gap, v, front: np.ndarray, leader: np.ndarray) -> np.ndarray:
    """Rajamani eq. 7.39 for every (run, vehicle): front/leader are (F, B, N) beacon fields
    of each vehicle's predecessor and leader (their commanded acceleration, SUMO's default);
    spacing a scalar or (B, N)."""
    shape = np.shape(gap)
    out = np.empty(shape)
    _cacc_each(alpha, _each(spacing, shape), _each(gap, shape), _each(v, shape), front, leader, out)
    return out


def cruise(p: Laws, v, v_des) -> np.ndarray:
    """Rajamani eq. 5.5 without the integral term: clip(-k_p (v - v_des), -ccDecel, ccAccel)."""
    shape = np.shape(v)
    out = np.empty(shape)
    _cruise_each(_each(v, shape), _each(v_des, shape), float(p.cc_kp), float(p.cc_decel), float(p.cc_accel), out)
    return out


def acc(p: Laws, gap, v, v_ahead, v_des, headway) -> np.ndarray:
    """Rajamani eq. 6.18 with SUMO's 2 m standstill, and its cruise override (docs/plexe.md);
    v_des and headway scalars or (B, N)."""
    shape = np.shape(gap)
    out = np.empty(shape)
    _acc_each(_each(gap, shape), _each(v, shape), _each(v_ahead, shape), _each(v_des, shape),
              _each(headway, shape), float(p.acc_lambda), float(p.cc_kp), float(p.cc_decel), float(p.cc_accel), out)
    return out
