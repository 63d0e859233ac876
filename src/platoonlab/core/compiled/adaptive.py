"""Kernel of the adaptive synchronization law and of linear consensus, its fixed-gain
case (:mod:`platoonlab.control.adaptive_sync`; Petrillo 2018 seed, "Safe
leader-Tracking", the law and the gain dynamics in docs/model.md):

    u_i = - sum_j alpha_ij k_ij^T [ r_i - r_j - d_ij ; v_i - v_j ; a_i - a_j ](t - tau_ij)
    k_ij' = zeta_ij * (errors)^2, by forward Euler on the step.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ...control.adaptive_sync import AdaptiveSync
from ..history import ACC, POS, SPD
from ._arrays import owned
from ._jit import part

# gains (B, E, 3) the controller state; zeta_dt (E, 3); d_const, d_speed, neg_weight (E,).
Adaptive = namedtuple("Adaptive", "gains zeta_dt d_const d_speed neg_weight adaptive speed_dependent")


def pack(controller: AdaptiveSync, n_runs: int) -> Adaptive:
    initial = owned(controller.initial_gains.T)  # (E, 3)
    return Adaptive(
        gains=owned(np.repeat(initial[None], n_runs, axis=0)),
        zeta_dt=owned(controller.zeta_dt[:, 0, :].T),
        d_const=owned(np.broadcast_to(controller.d_const, initial.shape[:1])),
        d_speed=owned(np.broadcast_to(controller.d_speed, initial.shape[:1])),
        neg_weight=owned(controller.neg_weight),
        adaptive=bool(controller.adaptive), speed_dependent=bool(controller.speed_dependent))


@part
def command(ctrl, ends, view, b, u):
    """u[b] of every vehicle (the leader's row stays 0), then the gains' Euler step."""
    for i in range(u.shape[1]):
        u[b, i] = 0.0
    snd, own = view.sender, view.own
    for e in range(ends.sender.size):
        err0 = own[b, e, POS] - snd[b, e, POS]
        if ctrl.speed_dependent:
            err0 = err0 - (ctrl.d_const[e] + ctrl.d_speed[e] * own[b, e, SPD])
        else:
            err0 = err0 - ctrl.d_const[e]
        err1 = own[b, e, SPD] - snd[b, e, SPD]
        err2 = own[b, e, ACC] - snd[b, e, ACC]
        g = ctrl.gains
        dot = (g[b, e, 0] * err0 + g[b, e, 1] * err1) + g[b, e, 2] * err2
        u[b, ends.receiver[e]] += dot * ctrl.neg_weight[e]
        if ctrl.adaptive:
            z = ctrl.zeta_dt
            g[b, e, 0] = g[b, e, 0] + z[e, 0] * err0 * err0
            g[b, e, 1] = g[b, e, 1] + z[e, 1] * err1 * err1
            g[b, e, 2] = g[b, e, 2] + z[e, 2] * err2 * err2


@part
def record(ctrl, b, row, link_records):
    """link_records[row, f, b, :] = rho, beta, gamma after this step's update."""
    for e in range(ctrl.gains.shape[1]):
        for f in range(3):
            link_records[row, f, b, e] = ctrl.gains[b, e, f]
