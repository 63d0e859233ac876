"""The resilient consensus with collaborative detection, written once
(:mod:`platoonlab.control.resilient` has the equations and the settings; Petrillo 2018
seed, "Resilient Cooperative Control Strategy" and Algorithm 1):

    gamma_ij = r_i(t) - r_j(t - tau_ij) - s_ij - tau_ij v0
    u_i      = -b (v_i - v0) - (1/Delta_i) sum_{j not in M_i} k_ij alpha_ij gamma_ij

with neighbour j flagged into M_i once |d_bar_i - gamma_ij| > delta (the belief d_bar_i
is the weighted mean of gamma over the links not yet flagged), or, with the predictive
detector (:mod:`platoonlab.control.predictive_detection`), once its beacons depart from
its own lag model (:mod:`.predictive_kernels`, the one statement of that detector).

Scalar Numba code for one run: the compiled tick inlines :func:`command` and
:func:`record`; the numpy engine's controllers run the same :func:`command` over their
(B, ...) arrays through :func:`command_runs`, and the junction's detection runs
Algorithm 1 through :func:`detection_runs` (docs/engine.md, "Written once").
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from . import predictive_kernels
from .predictive_detection import PredictiveResilientConsensus
from .resilient import ResilientConsensus
from ..core.arrays import owned
from ..core.history import FIELDS, POS, SPD
from ..core.kernels import kernel, part

KINDS = (ResilientConsensus, PredictiveResilientConsensus)  # exact types, as COMPILED_CONTROLLERS
SEED, PREDICTIVE = 0, 1  # Resilient.detector: Algorithm 1 or the predictive detector

Resilient = namedtuple("Resilient", [
    "flagged", "first_flag", "epsilon", "calm",  # (B, E) detection state
    "gamma", "degree", "belief", "best",  # (B, E), (B, N) x 3: scratch
    "weight", "k", "b_gain", "d_const", "d_speed", "v0_link", "v0_vehicle", "can_flag",
    "delta", "mitigation", "sequential", "readmit", "readmit_below", "readmit_after", "dt",
    "detector", "predictive"])  # SEED or PREDICTIVE; predictive.Predictive (no links for SEED)


def _predictive(controller, n_runs: int) -> predictive_kernels.Predictive:
    """The predictive detector's state and settings (PredictiveResilientConsensus.init and
    .detect: the same arrays, run first); an empty one (no links) for Algorithm 1."""
    if type(controller) is PredictiveResilientConsensus:
        return controller.kernel_arrays(controller.init(n_runs))
    return _no_predictive(n_runs)


def _no_predictive(n_runs: int) -> predictive_kernels.Predictive:
    """The predictive detector's arrays for no link: Algorithm 1 runs."""
    B, F = n_runs, len(FIELDS)
    return predictive_kernels.Predictive(np.zeros((B, 0, F)), np.zeros((B, 0)), np.zeros((B, 0, 3)), np.zeros(0),
                                         np.zeros(3), 0.0, 0.0, 0.0, 0.0, 0.0)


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
        readmit_after=float(controller.readmit_after), dt=float(controller.dt),
        detector=PREDICTIVE if type(controller) is PredictiveResilientConsensus else SEED,
        predictive=_predictive(controller, n_runs))


def with_state(c: Resilient, state) -> Resilient:
    """``c`` reading and writing the arrays of a numpy engine's ``state`` (DetectionState, or
    PredictiveState with the predictive detector's own arrays)."""
    c = c._replace(flagged=state.flagged, first_flag=state.first_flag, epsilon=state.epsilon, calm=state.calm)
    if c.detector == PREDICTIVE:
        c = c._replace(predictive=c.predictive._replace(last=state.last, last_gen=state.last_gen,
                                                        offset=state.offset))
    return c


def detection_arrays(state, gamma: np.ndarray, n_receivers: int, params) -> Resilient:
    """Algorithm 1's arrays alone (no law) over ``state``'s (B, E) arrays and this step's gamma;
    params: resilient.DetectionParams. The weights and can_flag come per run (detection_runs)."""
    B, E = gamma.shape
    zeros_e, zeros_n = np.zeros(E), np.zeros(n_receivers)
    readmit = params.readmit_below is not None
    return Resilient(
        flagged=state.flagged, first_flag=state.first_flag, epsilon=state.epsilon, calm=state.calm, gamma=gamma,
        degree=np.zeros((B, n_receivers)), belief=np.zeros((B, n_receivers)), best=np.zeros((B, n_receivers)),
        weight=zeros_e, k=zeros_e, b_gain=zeros_n, d_const=zeros_e, d_speed=zeros_e,
        v0_link=np.zeros(E, np.int64), v0_vehicle=np.zeros(n_receivers, np.int64), can_flag=np.zeros(E, np.bool_),
        delta=float(params.delta), mitigation=bool(params.mitigation), sequential=bool(params.sequential),
        readmit=readmit, readmit_below=float(params.readmit_below) if readmit else 0.0,
        readmit_after=float(params.readmit_after), dt=float(params.dt), detector=SEED,
        predictive=_no_predictive(B))


@kernel
def of_run(c, b):
    return Resilient(c.flagged[b], c.first_flag[b], c.epsilon[b], c.calm[b], c.gamma[b], c.degree[b], c.belief[b],
                     c.best[b], c.weight, c.k, c.b_gain, c.d_const, c.d_speed, c.v0_link, c.v0_vehicle, c.can_flag,
                     c.delta, c.mitigation, c.sequential, c.readmit, c.readmit_below, c.readmit_after, c.dt,
                     c.detector, predictive_kernels.of_run(c.predictive, b))


@kernel
def _trusted_weight(weight, mitigation, flagged):
    """alpha_ij of a link still trusted (or of every link without mitigation), else 0."""
    return weight * (0.0 if (mitigation and flagged) else 1.0)


@part
def _belief(c, ends):
    """degree_i = sum_j alpha_ij active_ij and belief_i = sum_j alpha_ij active_ij gamma_ij
    / degree_i (link order), then epsilon_ij = |belief_i - gamma_ij|."""
    c.degree[:] = 0.0
    c.belief[:] = 0.0
    for e in range(ends.receiver.size):
        w = _trusted_weight(c.weight[e], c.mitigation, c.flagged[e])
        i = ends.receiver[e]
        c.degree[i] += w
        c.belief[i] += w * c.gamma[e]
    for i in range(c.degree.size):
        c.belief[i] = c.belief[i] / c.degree[i]
    for e in range(ends.receiver.size):
        c.epsilon[e] = abs(c.belief[ends.receiver[e]] - c.gamma[e])


@kernel
def _candidate(epsilon, delta, can_flag, flagged):
    return epsilon > delta and can_flag and not flagged


@part
def _flag(c, e, t):
    c.flagged[e] = True
    if np.isnan(c.first_flag[e]):
        c.first_flag[e] = t


@part
def _algorithm_1(c, ends, t):
    """Algorithm 1 on this step's gamma: eps, flags into M_i, re-admission."""
    n_links = ends.receiver.size
    _belief(c, ends)
    if c.sequential and c.mitigation:
        # The worst candidate of each receiver first, then the belief again.
        while True:
            found = False
            c.best[:] = -np.inf
            for e in range(n_links):
                if _candidate(c.epsilon[e], c.delta, c.can_flag[e], c.flagged[e]):
                    found = True
                    i = ends.receiver[e]
                    if c.epsilon[e] > c.best[i]:
                        c.best[i] = c.epsilon[e]
            if not found:
                break
            for e in range(n_links):
                if _candidate(c.epsilon[e], c.delta, c.can_flag[e], c.flagged[e]) and c.epsilon[e] == c.best[ends.receiver[e]]:
                    _flag(c, e, t)
            _belief(c, ends)
    else:
        for e in range(n_links):
            if _candidate(c.epsilon[e], c.delta, c.can_flag[e], c.flagged[e]):
                _flag(c, e, t)
    if c.readmit:
        for e in range(n_links):
            if c.flagged[e] and c.epsilon[e] < c.readmit_below:
                c.calm[e] = c.calm[e] + c.dt
            else:
                c.calm[e] = 0.0
            if c.flagged[e] and c.calm[e] >= c.readmit_after:
                c.flagged[e] = False
                c.calm[e] = 0.0


@part
def command(c, ends, view, state, t, u):
    """u of one run from its current own state ``state`` (N, 4) and its view; updates M_i."""
    n_links = ends.receiver.size
    for e in range(n_links):
        i = ends.receiver[e]
        spacing = c.d_const[e] + c.d_speed[e] * state[i, SPD]
        v0 = view.sender[c.v0_link[e], SPD]
        c.gamma[e] = state[i, POS] - view.sender[e, POS] - spacing - view.age[e] * v0
    if c.detector == PREDICTIVE:
        predictive_kernels.detect(c.flagged, c.first_flag, c.epsilon, c.calm, c.can_flag, c.predictive, view.sender,
                                  view.age, t)
    else:
        _algorithm_1(c, ends, t)
    # Consensus over the links still trusted: degree and sum k alpha gamma, link order.
    c.degree[:] = 0.0
    c.belief[:] = 0.0  # reused for the weighted sum
    for e in range(n_links):
        w = _trusted_weight(c.weight[e], c.mitigation, c.flagged[e])
        i = ends.receiver[e]
        c.degree[i] += w
        c.belief[i] += c.k[e] * w * c.gamma[e]
    u[0] = 0.0
    for i in range(1, u.size):
        consensus = c.belief[i] / c.degree[i] if c.degree[i] > 0 else 0.0
        v0 = view.sender[c.v0_vehicle[i], SPD]
        u[i] = -c.b_gain[i] * (state[i, SPD] - v0) - consensus


@part
def record(c, row, link_records):
    """link_records[row, :, :] = epsilon, flagged (as 0/1) after this step (one run's (R, 2, E))."""
    for e in range(c.epsilon.size):
        link_records[row, 0, e] = c.epsilon[e]
        link_records[row, 1, e] = 1.0 if c.flagged[e] else 0.0


# What command reads of the view: the links' copies (E, 4) and ages (E,).
_View = namedtuple("_View", "sender age")


@kernel
def command_runs(c, ends, sender, age, state, t, u):
    """command for every run b of the numpy engine: sender (B, E, 4) the links' copies, age
    (B, E) [s], state (B, N, 4) the own states at t [s]; u (B, N) written, c's detection
    state updated."""
    for b in range(u.shape[0]):
        command(of_run(c, b), ends, _View(sender[b], age[b]), state[b], t, u[b])


@kernel
def detection_runs(c, ends, weight, can_flag, t):
    """Algorithm 1 alone for every run b, on c.gamma (B, E) as filled by the caller, with a
    weight and can_flag (B, E) of each run's own (the junction's members change): c's
    flagged, first_flag, epsilon and calm updated."""
    for b in range(c.gamma.shape[0]):
        run = Resilient(c.flagged[b], c.first_flag[b], c.epsilon[b], c.calm[b], c.gamma[b], c.degree[b], c.belief[b],
                        c.best[b], weight[b], c.k, c.b_gain, c.d_const, c.d_speed, c.v0_link, c.v0_vehicle,
                        can_flag[b], c.delta, c.mitigation, c.sequential, c.readmit, c.readmit_below,
                        c.readmit_after, c.dt, c.detector, predictive_kernels.of_run(c.predictive, b))
        _algorithm_1(run, ends, t)
