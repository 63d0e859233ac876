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

from ..core.history import FIELDS
from ..core.jitable import kernel_module
from ..network.topology import Links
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
    last: np.ndarray  # (B, E, F) the last beacon's claim (r, v, a, u)
    last_gen: np.ndarray  # (B, E) its generation time [s] (nan: none yet)
    offset: np.ndarray  # (B, E, 3) o: the accumulated excess of the innovations (r, v, a)


def _kernels():
    """control/predictive_kernels.py, the detector's one statement (imports Numba if present)."""
    return kernel_module("platoonlab.control.predictive_kernels")


class PredictiveResilientConsensus(ResilientConsensus):
    """The resilient law of :mod:`.resilient` with the predictive detector in place of
    Algorithm 1. The detector's update is written once, as scalar code in
    :mod:`platoonlab.control.predictive_kernels`, which the law's kernel
    (:mod:`.resilient_kernels`) calls on both engines (docs/engine.md)."""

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
        B, E = n_runs, self.links.size
        return PredictiveState(np.zeros((B, E), bool), np.full((B, E), np.nan), np.zeros((B, E)), np.zeros((B, E)),
                               np.zeros((B, E, len(FIELDS))), np.full((B, E), np.nan), np.zeros((B, E, 3)))

    def kernel_arrays(self, state: PredictiveState):
        """The kernels' :class:`~platoonlab.control.predictive_kernels.Predictive`: the state's
        arrays (shared, not copied) and this detector's settings."""
        p = self.predictive
        tolerance = np.array([p.position_tolerance, p.speed_tolerance, p.acceleration_tolerance])
        # Generation times closer than half a step are the same beacon (t - age is recomputed every step).
        return _kernels().Predictive(state.last, state.last_gen, state.offset, self.sender_lag, tolerance,
                                     float(p.command_change), float(p.command_rate), float(p.readmit_score),
                                     float(p.readmit_after), 0.5 * self.dt)
