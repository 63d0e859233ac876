"""Kernel of the resilient consensus with collaborative detection
(:mod:`platoonlab.control.resilient`; Petrillo 2018 seed, "Resilient Cooperative Control
Strategy" and Algorithm 1):

    gamma_ij = r_i(t) - r_j(t - tau_ij) - s_ij - tau_ij v0
    u_i      = -b (v_i - v0) - (1/Delta_i) sum_{j not in M_i} k_ij alpha_ij gamma_ij

with neighbour j flagged into M_i once |d_bar_i - gamma_ij| > delta (the belief d_bar_i
is the weighted mean of gamma over the links not yet flagged).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ...control.resilient import ResilientConsensus
from ..history import POS, SPD
from ._arrays import owned
from ._jit import part

Resilient = namedtuple("Resilient", [
    "flagged", "first_flag", "epsilon", "calm",  # (B, E) detection state
    "gamma", "degree", "belief", "best",  # (B, E), (B, N) x 3: scratch
    "weight", "k", "b_gain", "d_const", "d_speed", "v0_link", "v0_vehicle", "can_flag",
    "delta", "mitigation", "sequential", "readmit", "readmit_below", "readmit_after", "dt"])


def pack(controller: ResilientConsensus, n_runs: int) -> Resilient:
    links = controller.links
    E, N = links.size, links.n
    f64 = lambda x: owned(np.broadcast_to(x, (E,)))  # noqa: E731
    readmit = controller.readmit_below is not None
    return Resilient(
        flagged=np.zeros((n_runs, E), np.bool_), first_flag=np.full((n_runs, E), np.nan),
        epsilon=np.zeros((n_runs, E)), calm=np.zeros((n_runs, E)),
        gamma=np.zeros((n_runs, E)), degree=np.zeros((n_runs, N)), belief=np.zeros((n_runs, N)),
        best=np.zeros((n_runs, N)),
        weight=f64(links.weight), k=f64(controller.k), b_gain=owned(controller.b),
        d_const=f64(controller.d_const), d_speed=f64(controller.d_speed),
        v0_link=owned(controller.v0_link, np.int64),
        v0_vehicle=owned(controller.v0_vehicle, np.int64),
        can_flag=owned(controller.can_flag, np.bool_),
        delta=float(controller.delta), mitigation=bool(controller.mitigation),
        sequential=bool(controller.sequential), readmit=readmit,
        readmit_below=float(controller.readmit_below) if readmit else 0.0,
        readmit_after=float(controller.readmit_after), dt=float(controller.dt))


@part
def _belief(c, ends, b):
    """degree_i = sum_j alpha_ij active_ij and belief_i = sum_j alpha_ij active_ij gamma_ij
    / degree_i (link order), then epsilon_ij = |belief_i - gamma_ij|."""
    for i in range(c.degree.shape[1]):
        c.degree[b, i] = 0.0
        c.belief[b, i] = 0.0
    for e in range(ends.receiver.size):
        w = c.weight[e] * (0.0 if (c.mitigation and c.flagged[b, e]) else 1.0)
        i = ends.receiver[e]
        c.degree[b, i] += w
        c.belief[b, i] += w * c.gamma[b, e]
    for i in range(c.degree.shape[1]):
        c.belief[b, i] = c.belief[b, i] / c.degree[b, i]
    for e in range(ends.receiver.size):
        c.epsilon[b, e] = abs(c.belief[b, ends.receiver[e]] - c.gamma[b, e])


@part
def _is_candidate(c, b, e):
    return c.epsilon[b, e] > c.delta and c.can_flag[e] and not c.flagged[b, e]


@part
def command(c, ends, view, state, b, t, u):
    """u[b] from the current own state ``state`` (N, 4) and the view; updates M_i."""
    n_links = ends.receiver.size
    for e in range(n_links):
        i = ends.receiver[e]
        spacing = c.d_const[e] + c.d_speed[e] * state[i, SPD]
        v0 = view.sender[b, c.v0_link[e], SPD]
        c.gamma[b, e] = state[i, POS] - view.sender[b, e, POS] - spacing - view.age[b, e] * v0
    _belief(c, ends, b)
    if c.sequential and c.mitigation:
        # Worst candidate of each receiver first, then the belief again (numpy: best via maximum.at).
        while True:
            found = False
            for i in range(c.best.shape[1]):
                c.best[b, i] = -np.inf
            for e in range(n_links):
                if _is_candidate(c, b, e):
                    found = True
                    i = ends.receiver[e]
                    if c.epsilon[b, e] > c.best[b, i]:
                        c.best[b, i] = c.epsilon[b, e]
            if not found:
                break
            for e in range(n_links):
                if _is_candidate(c, b, e) and c.epsilon[b, e] == c.best[b, ends.receiver[e]]:
                    c.flagged[b, e] = True
                    if np.isnan(c.first_flag[b, e]):
                        c.first_flag[b, e] = t
            _belief(c, ends, b)
    else:
        for e in range(n_links):
            if _is_candidate(c, b, e):
                c.flagged[b, e] = True
                if np.isnan(c.first_flag[b, e]):
                    c.first_flag[b, e] = t
    if c.readmit:
        for e in range(n_links):
            if c.flagged[b, e] and c.epsilon[b, e] < c.readmit_below:
                c.calm[b, e] = c.calm[b, e] + c.dt
            else:
                c.calm[b, e] = 0.0
            if c.flagged[b, e] and c.calm[b, e] >= c.readmit_after:
                c.flagged[b, e] = False
                c.calm[b, e] = 0.0
    # Consensus over the links still trusted: degree and sum k alpha gamma, link order.
    for i in range(u.shape[1]):
        c.degree[b, i] = 0.0
        c.belief[b, i] = 0.0  # reused for the weighted sum
    for e in range(n_links):
        w = c.weight[e] * (0.0 if (c.mitigation and c.flagged[b, e]) else 1.0)
        i = ends.receiver[e]
        c.degree[b, i] += w
        c.belief[b, i] += c.k[e] * w * c.gamma[b, e]
    u[b, 0] = 0.0
    for i in range(1, u.shape[1]):
        consensus = c.belief[b, i] / c.degree[b, i] if c.degree[b, i] > 0 else 0.0
        v0 = view.sender[b, c.v0_vehicle[i], SPD]
        u[b, i] = -c.b_gain[i] * (state[i, SPD] - v0) - consensus


@part
def record(c, b, row, link_records):
    """link_records[row, :, b, :] = epsilon, flagged (as 0/1) after this step."""
    for e in range(c.epsilon.shape[1]):
        link_records[row, 0, b, e] = c.epsilon[b, e]
        link_records[row, 1, b, e] = 1.0 if c.flagged[b, e] else 0.0
