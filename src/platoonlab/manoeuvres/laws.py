"""The longitudinal laws a manoeuvre run selects from, per vehicle and step (docs/manoeuvres.md, "Laws").

The same equations as control/plexe.py (SUMO's CC model, docs/plexe.md), written for
per-(run, vehicle) neighbours: the fixed platoon's controllers read fixed links, these
read the neighbour each vehicle's formation names.
"""

from __future__ import annotations

import numpy as np

from ..core.history import CTL, SPD
from ..control.plexe import RADAR_RANGE, STANDSTILL
from .setup import Laws


def cacc_gains(p: Laws) -> tuple[float, float, float, float, float]:
    """alpha1..alpha5 of Rajamani eq. 7.39 (docs/plexe.md)."""
    root = np.sqrt(p.xi * p.xi - 1.0)
    return (1.0 - p.c1, p.c1, -(2.0 * p.xi - p.c1 * (p.xi + root)) * p.omega_n,
            -(p.xi + root) * p.omega_n * p.c1, -p.omega_n * p.omega_n)


def cacc(alpha, spacing, gap, v, front: np.ndarray, leader: np.ndarray) -> np.ndarray:
    """Rajamani eq. 7.39: front/leader are (F, B, N) beacon fields of each vehicle's
    predecessor and leader (their commanded acceleration, SUMO's default)."""
    a1, a2, a3, a4, a5 = alpha
    with np.errstate(invalid="ignore"):
        return (a1 * front[CTL] + a2 * leader[CTL] + a3 * (v - front[SPD]) + a4 * (v - leader[SPD])
                + a5 * (spacing - gap))


def cruise(p: Laws, v, v_des) -> np.ndarray:
    """Rajamani eq. 5.5 without the integral term: clip(-k_p (v - v_des), -ccDecel, ccAccel)."""
    return np.clip(-p.cc_kp * (v - v_des), -p.cc_decel, p.cc_accel)


def acc(p: Laws, gap, v, v_ahead, v_des, headway) -> np.ndarray:
    """Rajamani eq. 6.18 with SUMO's 2 m standstill, and its cruise override (docs/plexe.md)."""
    with np.errstate(invalid="ignore"):
        u_acc = -1.0 / headway * (v - v_ahead + p.acc_lambda * (-gap + headway * v + STANDSTILL))
    u_cc = cruise(p, v, v_des)
    return np.where((gap > RADAR_RANGE) | (u_cc < u_acc), u_cc, u_acc)
