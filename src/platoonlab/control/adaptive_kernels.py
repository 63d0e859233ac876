"""The adaptive synchronization law and linear consensus, its fixed-gain case, written
once (:mod:`platoonlab.control.adaptive_sync` has the equations and the settings;
Petrillo 2018 seed, "Safe leader-Tracking", the law and the gain dynamics in docs/model.md):

    u_i = - sum_j alpha_ij k_ij^T [ r_i - r_j - d_ij ; v_i - v_j ; a_i - a_j ](t - tau_ij)
    k_ij' = zeta_ij * (errors)^2, by forward Euler on the step.

Scalar Numba code for one run: :func:`link_terms` computes each link's term
-alpha_ij k_ij^T e_ij and steps the gains; the compiled tick sums the terms into each
receiver's command with its saturation (engine/compiled/adaptive.py), and the numpy
engine's ``AdaptiveSync.step`` runs :func:`command_runs`, the same terms summed by
receiver in link order (docs/engine.md, "Written once").
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .adaptive_sync import AdaptiveSync
from ..core.arrays import owned
from ..core.history import ACC, POS, SPD
from ..core.kernels import kernel, part

# Fields first (structure of arrays): the per-link loops of a step run over contiguous
# rows, which the compiler turns into vector instructions (each lane one link, every
# operation the scalar one: the same numbers).
# gains (B, 3, E) the controller state; zeta_dt (3, E); d_const, d_speed, neg_weight (E,);
# errors, increments (B, 3, E): each link's errors and gain steps zeta_dt * err * err, which
# change only with the link's copy (View.changed), computed then with the same operations;
# terms (B, E): -alpha_ij k_ij^T e_ij of the step; receiver (E,) uint64 each link's receiver;
# same (E,) bool: link e has the receiver of link e - 1 (see link_runs; (0,) if the links
# are not in runs of one receiver each);
# flat_gains, flat_increments (B, 3E): views of gains and increments.
Adaptive = namedtuple("Adaptive", "gains zeta_dt d_const d_speed neg_weight adaptive speed_dependent errors "
                                  "increments terms receiver same flat_gains flat_increments")


def pack(controller: AdaptiveSync, n_runs: int) -> Adaptive:
    initial = owned(controller.initial_gains)  # (3, E)
    n_links = initial.shape[1]
    gains = owned(np.repeat(initial[None], n_runs, axis=0))
    increments = np.zeros((n_runs,) + initial.shape)
    return Adaptive(
        gains=gains,
        zeta_dt=owned(controller.zeta_dt[:, 0, :]),
        d_const=owned(np.broadcast_to(controller.d_const, (n_links,))),
        d_speed=owned(np.broadcast_to(controller.d_speed, (n_links,))),
        neg_weight=owned(controller.neg_weight),
        adaptive=bool(controller.adaptive), speed_dependent=bool(controller.speed_dependent),
        errors=np.zeros((n_runs,) + initial.shape), increments=increments,
        terms=np.zeros((n_runs, n_links)),
        # unsigned: an index the compiler need not check for a negative value
        receiver=owned(controller.links.receiver, np.uint64),
        same=link_runs(controller.links.receiver, controller.links.n),
        flat_gains=gains.reshape(n_runs, -1), flat_increments=increments.reshape(n_runs, -1))


def link_runs(receiver: np.ndarray, n_vehicles: int) -> np.ndarray:
    """(E,) bool: whether link e has the receiver of link e - 1, when the links come in runs
    of one receiver each (Links.from_adjacency's order) and every follower has a link: then
    command keeps each receiver's sum in a register. Else (0,), and command adds the terms
    into u by receiver index."""
    degree = np.bincount(receiver, minlength=n_vehicles)
    if np.any(np.diff(receiver) < 0) or np.any(degree[1:] == 0):
        return np.zeros(0, np.bool_)
    same = np.zeros(receiver.size, np.bool_)
    same[1:] = receiver[1:] == receiver[:-1]
    return same


@kernel
def of_run(ctrl, b):
    return Adaptive(ctrl.gains[b], ctrl.zeta_dt, ctrl.d_const, ctrl.d_speed, ctrl.neg_weight, ctrl.adaptive,
                    ctrl.speed_dependent, ctrl.errors[b], ctrl.increments[b], ctrl.terms[b], ctrl.receiver,
                    ctrl.same, ctrl.flat_gains[b], ctrl.flat_increments[b])


@part
def errors_of_link(ctrl, view, e):
    """Link e's errors [r_i - r_j - d_ij, v_i - v_j, a_i - a_j] and gain steps, from its copy."""
    snd, own, z, err, inc = view.sender[e], view.own[e], ctrl.zeta_dt, ctrl.errors, ctrl.increments
    err0 = own[POS] - snd[POS]
    if ctrl.speed_dependent:
        err0 = err0 - (ctrl.d_const[e] + ctrl.d_speed[e] * own[SPD])
    else:
        err0 = err0 - ctrl.d_const[e]
    err1, err2 = own[SPD] - snd[SPD], own[ACC] - snd[ACC]
    err[0, e], err[1, e], err[2, e] = err0, err1, err2
    inc[0, e] = z[0, e] * err0 * err0
    inc[1, e] = z[1, e] * err1 * err1
    inc[2, e] = z[2, e] * err2 * err2


@part
def link_terms(ctrl, view):
    """Each link's term -alpha_ij k_ij^T e_ij into ctrl.terms, then the gains' Euler step;
    one run. The errors and gain steps are computed again only for the links whose copy
    changed (view.changed[:view.n_changed[0]])."""
    for q in range(view.n_changed[0]):
        errors_of_link(ctrl, view, view.changed[q])
    g0, g1, g2 = ctrl.gains[0], ctrl.gains[1], ctrl.gains[2]
    e0, e1, e2 = ctrl.errors[0], ctrl.errors[1], ctrl.errors[2]
    terms, weight = ctrl.terms, ctrl.neg_weight
    for e in range(terms.size):
        terms[e] = ((g0[e] * e0[e] + g1[e] * e1[e]) + g2[e] * e2[e]) * weight[e]
    if ctrl.adaptive:
        # One loop over the 3E gains (flat views of the same memory): the compiler
        # vectorizes it; three rows of E = 14 links in one loop it left scalar.
        gains, increments = ctrl.flat_gains, ctrl.flat_increments
        for q in range(gains.size):
            gains[q] = gains[q] + increments[q]


# The view as command_runs hands it to link_terms: every copy new at every step.
_View = namedtuple("_View", "sender own changed n_changed")


@kernel
def command_runs(ctrl, sender, own, changed, every, u):
    """The numpy engine's step: sender, own (B, E, 4) the links' copies, changed (E,) uint64
    every link and every = [E] (each copy is taken as new); u (B, N) written, each
    receiver's terms summed in link order from 0.0 (Links.receiver_sum's order)."""
    n_links = sender.shape[1]
    for b in range(u.shape[0]):
        run = of_run(ctrl, b)
        link_terms(run, _View(sender[b], own[b], changed, every))
        u_b = u[b]
        for i in range(u_b.size):
            u_b[i] = 0.0
        for e in range(n_links):
            u_b[run.receiver[e]] += run.terms[e]


@part
def record(ctrl, row, link_flat):
    """link_flat[row] = rho, beta, gamma (E each) after this step's update: one run's (R, 3E)
    view of its link records, filled in one loop from the flat gains."""
    out, gains = link_flat[row], ctrl.flat_gains
    for q in range(gains.size):
        out[q] = gains[q]
