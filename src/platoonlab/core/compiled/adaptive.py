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
from ._jit import kernel, part

# Fields first (structure of arrays): the per-link loops of a step run over contiguous
# rows, which the compiler turns into vector instructions (each lane one link, every
# operation the scalar one: the same numbers).
# gains (B, 3, E) the controller state; zeta_dt (3, E); d_const, d_speed, neg_weight (E,);
# errors, increments (B, 3, E): each link's errors and gain steps zeta_dt * err * err, which
# change only with the link's copy (View.changed), computed then with the same operations;
# terms (B, E): -alpha_ij k_ij^T e_ij of the step; by_receiver[receiver_start[i]:
# receiver_start[i + 1]]: vehicle i's links in link order.
Adaptive = namedtuple("Adaptive", "gains zeta_dt d_const d_speed neg_weight adaptive speed_dependent errors "
                                  "increments terms by_receiver receiver_start")


def pack(controller: AdaptiveSync, n_runs: int) -> Adaptive:
    initial = owned(controller.initial_gains)  # (3, E)
    receiver, n_vehicles = controller.links.receiver, controller.links.n
    n_links = initial.shape[1]
    return Adaptive(
        gains=owned(np.repeat(initial[None], n_runs, axis=0)),
        zeta_dt=owned(controller.zeta_dt[:, 0, :]),
        d_const=owned(np.broadcast_to(controller.d_const, (n_links,))),
        d_speed=owned(np.broadcast_to(controller.d_speed, (n_links,))),
        neg_weight=owned(controller.neg_weight),
        adaptive=bool(controller.adaptive), speed_dependent=bool(controller.speed_dependent),
        errors=np.zeros((n_runs,) + initial.shape), increments=np.zeros((n_runs,) + initial.shape),
        terms=np.zeros((n_runs, n_links)),
        by_receiver=owned(np.argsort(receiver, kind="stable"), np.int64),
        receiver_start=owned(np.searchsorted(np.sort(receiver), np.arange(n_vehicles + 1)), np.int64))


@kernel
def of_run(ctrl, b):
    return Adaptive(ctrl.gains[b], ctrl.zeta_dt, ctrl.d_const, ctrl.d_speed, ctrl.neg_weight, ctrl.adaptive,
                    ctrl.speed_dependent, ctrl.errors[b], ctrl.increments[b], ctrl.terms[b], ctrl.by_receiver,
                    ctrl.receiver_start)


@part
def errors_of_link(ctrl, view, e):
    """Link e's errors [r_i - r_j - d_ij, v_i - v_j, a_i - a_j] and gain steps, from its copy."""
    snd, own, z, err, inc = view.sender, view.own, ctrl.zeta_dt, ctrl.errors, ctrl.increments
    err0 = own[e, POS] - snd[e, POS]
    if ctrl.speed_dependent:
        err0 = err0 - (ctrl.d_const[e] + ctrl.d_speed[e] * own[e, SPD])
    else:
        err0 = err0 - ctrl.d_const[e]
    err[0, e] = err0
    err[1, e] = own[e, SPD] - snd[e, SPD]
    err[2, e] = own[e, ACC] - snd[e, ACC]
    for f in range(3):
        inc[f, e] = z[f, e] * err[f, e] * err[f, e]


@part
def command(ctrl, view, u):
    """u of every vehicle, then the gains' Euler step; one run. Each receiver's sum runs
    over its links in link order from 0.0, as Links.receiver_sum does (the leader, with
    no links, gets 0)."""
    for q in range(view.n_changed[0]):
        errors_of_link(ctrl, view, view.changed[q])
    g0, g1, g2 = ctrl.gains[0], ctrl.gains[1], ctrl.gains[2]
    e0, e1, e2 = ctrl.errors[0], ctrl.errors[1], ctrl.errors[2]
    terms, weight = ctrl.terms, ctrl.neg_weight
    for e in range(terms.size):
        terms[e] = ((g0[e] * e0[e] + g1[e] * e1[e]) + g2[e] * e2[e]) * weight[e]
    if ctrl.adaptive:
        i0, i1, i2 = ctrl.increments[0], ctrl.increments[1], ctrl.increments[2]
        for e in range(terms.size):
            g0[e] = g0[e] + i0[e]
            g1[e] = g1[e] + i1[e]
            g2[e] = g2[e] + i2[e]
    for i in range(u.size):
        total = 0.0
        for p in range(ctrl.receiver_start[i], ctrl.receiver_start[i + 1]):
            total += terms[ctrl.by_receiver[p]]
        u[i] = total


@part
def record(ctrl, row, link_records):
    """link_records[row, f, :] = rho, beta, gamma after this step's update (one run's (R, 3, E))."""
    for f in range(3):
        for e in range(ctrl.gains.shape[1]):
            link_records[row, f, e] = ctrl.gains[f, e]
