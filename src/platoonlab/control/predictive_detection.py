"""A detector that stays silent through manoeuvres and losses (``detector = "predictive"``,
beyond the seed; docs/attacks.md, "Predictive detection").

Algorithm 1 compares each neighbour's spacing error with the others' (the belief): during
a manoeuvre honest spacing errors legitimately differ along the platoon and the
information-age compensation ``tau v0`` uses the leader's speed, not the neighbour's, so
honest links cross delta (issue 14). This detector asks instead whether each neighbour's
*own* beacons are consistent with the third-order lag model every platoon member obeys
(r' = v, v' = a, a' = (u - a)/T_j, T_j the sender's engine lag, shared at platoon
formation), given the command it declares.

Per link i <- j, when a beacon newer than the last one arrives (generation times t_{k-1},
t_k, gap h = t_k - t_{k-1}; claimed y = (r, v, a) and declared command u):

    g1 = 1 - e^{-h/T},  g2 = h - T g1,  g3 = h^2/2 - T h + T^2 g1
    prediction  a^ = a e^{-h/T} + u g1
                v^ = v + a T g1 + u g2
                r^ = r + v h + a T g2 + u g3          (exact for u held over the gap)
    innovation  nu = y_k - y^_k

The command held in the prediction is u_{k-1}, the one the previous beacon declares
(a beacon carries the command applied over the step before it); the new beacon declares
u_k, the command at the end of the gap, and du = u_k - u_{k-1}. An honest command jumps
when its sender's own information updates (a fresh leader beacon moves v0, a fresh
neighbour beacon moves gamma), so between the two declared values it may switch at any
instant: one switch at time s moves the innovation by du (g_f(h) - g_f(h - s)), anywhere
between 0 and du g_f(h) (g_r = g3, g_v = g2, g_a = g1). Beyond one switch, an honest
command stays within D(h) = D0 + J h of that path (D0, J: calibrated on honest runs of
the seed's manoeuvre with losses and bursts, benchmarks/detection.py; the allowance grows
with the gap because a longer gap holds more of the sender's own updates). With a
tolerance tol_f for the localisation noise and integrator error the simulator does not
otherwise model, an honest innovation satisfies, field by field,

    |nu_f - du g_f / 2| <= bound_f = |du| g_f / 2 + D(h) g_f + tol_f

and a beacon inside these bounds is *consistent*. A spoofed vehicle declares the
command its controller computed while its actuator adds an offset O: its acceleration
innovation carries O g1 beyond any declared switch, so it is inconsistent once
O > D(h) (detected for gaps h < (O - D0) / J); a position lie of L metres is
inconsistent once L > bound_r (about tol_r for 10 Hz beacons).

The detector keeps per link and field the offset o_f: the sum of the innovations' excess
beyond their honest interval, nu_f - clip(nu_f, c_f - bound_f, c_f + bound_f) (0 for a
consistent beacon; an honest sender has o = 0). The score is max_f |o_f| / bound_f; j
joins M_i when it exceeds 1 (the leader is trusted, as in Algorithm 1). A lie that
persists keeps its offset (a +5 m position lie: o_r = 5 m - bound_r at its first beacon,
then consistent beacons); a lie that stops jumps back and cancels it (o returns to 0); a
vehicle whose motion departs from its declared command adds to o_a at every beacon and
stays distrusted. Hysteresis: a flagged j is re-admitted once its score stays below
``readmit_score`` (< 1) for ``readmit_after`` seconds of beacons.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import ACC, CTL, FIELDS, POS, SPD
from ..network.topology import Links
from ..network.view import LinkView
from .resilient import ResilientConsensus


@dataclass(frozen=True)
class PredictiveParams:
    """The predictive detector's settings (module docstring; units in brackets)."""

    command_change: float  # D0 [m/s^2] an honest command's change between two beacons ...
    command_rate: float  # J [m/s^3] ... plus this per second of gap
    position_tolerance: float  # tol_r [m]
    speed_tolerance: float  # tol_v [m/s]
    acceleration_tolerance: float  # tol_a [m/s^2]
    readmit_score: float  # re-admit below this score ... [-]
    readmit_after: float  # ... held for this long [s]
    mitigation: bool


@dataclass
class PredictiveState:
    flagged: np.ndarray  # (B, E) j in M_i
    first_flag: np.ndarray  # (B, E) time of the first flag [s] (nan: never)
    epsilon: np.ndarray  # (B, E) the score of the last beacon [-]
    calm: np.ndarray  # (B, E) time the score has stayed below readmit_score [s]
    last: np.ndarray  # (F, B, E) the last beacon's claim (r, v, a, u)
    last_gen: np.ndarray  # (B, E) its generation time [s] (nan: none yet)
    offset: np.ndarray  # (3, B, E) o: the accumulated excess of the innovations (r, v, a)


def gap_terms(h: np.ndarray, lag: np.ndarray):
    """e^{-h/T}, g1, g2, g3 of the module docstring for gaps h [s] and lags T [s]."""
    g1 = -np.expm1(-h / lag)
    return 1.0 - g1, g1, h - lag * g1, 0.5 * h * h - lag * h + lag * lag * g1


def innovation_bounds(h: np.ndarray, du: np.ndarray, lag: np.ndarray, params: PredictiveParams):
    """(3, ...) centre and half-width of an honest (nu_r, nu_v, nu_a) after a gap h [s] whose
    declared command moved by du [m/s^2] (module docstring)."""
    _, g1, g2, g3 = gap_terms(h, lag)
    g = np.stack([g3, g2, g1])
    allow = params.command_change + params.command_rate * h
    tol = np.array([params.position_tolerance, params.speed_tolerance, params.acceleration_tolerance])
    tol = tol.reshape((3,) + (1,) * np.ndim(h))
    return 0.5 * du * g, 0.5 * np.abs(du) * g + allow * g + tol


def innovation(claim: np.ndarray, last: np.ndarray, h: np.ndarray, lag: np.ndarray, params: PredictiveParams):
    """The innovation nu (3, n) of n new beacons ``claim`` (F, n) after the previous ones
    ``last`` (F, n), gaps h (n,) [s], sender lags (n,) [s], and its honest centre and
    half-width (module docstring)."""
    decay, g1, g2, g3 = gap_terms(h, lag)
    r, v, a, u = last[POS], last[SPD], last[ACC], last[CTL]
    predicted = np.stack([r + v * h + a * lag * g2 + u * g3, v + a * lag * g1 + u * g2, a * decay + u * g1])
    centre, bound = innovation_bounds(h, claim[CTL] - u, lag, params)
    return claim[:ACC + 1] - predicted, centre, bound


def implied_command_change(h, nu, centre, du, lag) -> np.ndarray:
    """The smallest D that makes an innovation consistent without tolerances: max over the
    fields of (|nu_f - du g_f / 2| - |du| g_f / 2) / g_f [m/s^2] (calibration of D0 and J,
    benchmarks/detection.py)."""
    _, g1, g2, g3 = gap_terms(h, lag)
    g = np.stack([g3, g2, g1])
    with np.errstate(divide="ignore", invalid="ignore"):
        return ((np.abs(nu - centre) - 0.5 * np.abs(du) * g) / g).max(axis=0)


def new_beacons(gen: np.ndarray, state: PredictiveState, resolution: float):
    """(runs, links) indices of the links whose freshest beacon is newer than the last one
    seen (generation times closer than ``resolution`` [s] are the same beacon)."""
    return np.nonzero(gen > state.last_gen + resolution)  # NaN (none seen yet) compares False


def predictive_detection(claim: np.ndarray, gen: np.ndarray, lag: np.ndarray, can_flag: np.ndarray,
                         state: PredictiveState, t: float, params: PredictiveParams,
                         resolution: float) -> PredictiveState:
    """One step for every link at once.

    claim: (F, B, E) the freshest delivered beacon's fields; gen: (B, E) its generation
    time [s]; lag: (E,) the sender's engine lag [s]; can_flag: (E,) links that may be
    flagged; resolution [s]: generation times closer than this are the same beacon (half a
    step: t - age is recomputed every step). Only the links with a new beacon change.
    """
    state = PredictiveState(*(x.copy() for x in (state.flagged, state.first_flag, state.epsilon, state.calm,
                                                   state.last, state.last_gen, state.offset)))
    first_seen = np.isnan(state.last_gen)
    state.last[:, first_seen] = claim[:, first_seen]
    state.last_gen[first_seen] = gen[first_seen]
    b, e = new_beacons(gen, state, resolution)
    if b.size == 0:
        return state
    h = gen[b, e] - state.last_gen[b, e]
    nu, centre, bound = innovation(claim[:, b, e], state.last[:, b, e], h, lag[e], params)
    excess = nu - np.clip(nu, centre - bound, centre + bound)  # 0 for a consistent beacon
    offset = state.offset[:, b, e] + excess
    score = (np.abs(offset) / bound).max(axis=0)
    flagged = state.flagged[b, e]
    raise_flag = (score > 1.0) & can_flag[e] & ~flagged
    flagged = flagged | raise_flag
    first = state.first_flag[b, e]
    first = np.where(raise_flag & np.isnan(first), t, first)
    calm = np.where(flagged & (score < params.readmit_score), state.calm[b, e] + h, 0.0)
    back = flagged & (calm >= params.readmit_after)

    state.offset[:, b, e] = offset
    state.epsilon[b, e] = score
    state.flagged[b, e] = flagged & ~back
    state.first_flag[b, e] = first
    state.calm[b, e] = np.where(back, 0.0, calm)
    state.last[:, b, e] = claim[:, b, e]
    state.last_gen[b, e] = gen[b, e]
    return state


class PredictiveResilientConsensus(ResilientConsensus):
    """The resilient law of :mod:`.resilient` with the predictive detector in place of
    Algorithm 1 (runs on the numpy engine: no compiled kernel, docs/engine.md)."""

    detector = "predictive"

    def __init__(self, links: Links, d_const: np.ndarray, d_speed: np.ndarray, b: np.ndarray, k: np.ndarray,
                 dt: float, lag: np.ndarray, params: PredictiveParams):
        """lag: (N,) engine lag T_j of every vehicle [s]; see ResilientConsensus for the rest."""
        super().__init__(links, d_const, d_speed, b, k, dt, mitigation=params.mitigation)
        self.predictive = params
        self.sender_lag = np.asarray(lag, dtype=float)[links.sender]

    def link_fields(self) -> np.ndarray:
        """The law reads positions and v0; the detector reads every field of every link."""
        return np.ones((len(FIELDS), self.links.size), bool)

    def init(self, n_runs: int) -> PredictiveState:
        E = self.links.size
        zeros = lambda *shape: np.zeros(shape)  # noqa: E731
        return PredictiveState(np.zeros((n_runs, E), bool), np.full((n_runs, E), np.nan), zeros(n_runs, E),
                               zeros(n_runs, E), zeros(len(FIELDS), n_runs, E), np.full((n_runs, E), np.nan),
                               zeros(3, n_runs, E))

    def detect(self, view: LinkView, sensors, gamma: np.ndarray, state: PredictiveState) -> PredictiveState:
        gen = sensors.time - np.asarray(view.age)
        return predictive_detection(view.sender, gen, self.sender_lag, self.can_flag, state, sensors.time,
                                    self.predictive, 0.5 * self.dt)
