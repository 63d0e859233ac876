"""Resilient consensus with collaborative detection (Petrillo 2018 seed, "Resilient
Cooperative Control Strategy" and Algorithm 1; Petrillo, Pescapé, Santini, Computer
Communications 122, 2018).

For follower i, neighbours j (alpha_ij > 0), the leader's speed v0 (from its beacon),
information ages tau_ij(t) and the spacing policy s_ij:

    d_ij(t)     = r_i(t) - r_j(t - tau_ij(t)) - s_ij
    gamma_ij(t) = d_ij(t) - tau_ij(t) v0          (the information age compensated)
    u_i(t)      = -b (v_i(t) - v0) - (1/Delta_i) sum_{j not in M_i} k_ij alpha_ij gamma_ij(t)

Algorithm 1 (collaborative detection), at every step: the belief
d_bar_i = (1/Delta_i) sum_j alpha_ij gamma_ij, and every follower j (the leader is
trusted) with eps_ij = |d_bar_i - gamma_ij| > delta is added to M_i; from then on its
information is discarded (``mitigation``; off: flags are recorded, nothing discarded).

Choices where the seed is silent (documented):
- Delta_i and the belief run over the links not yet in M_i (a discarded neighbour stops
  corrupting the belief and the normalization keeps the consensus gain);
- the seed flags every j of one pass against the same belief (``sequential = false``).
  With many neighbours one liar shifts the belief and honest neighbours cross delta in
  the same pass; ``sequential = true`` (beyond the seed) flags the worst neighbour,
  recomputes the belief and repeats;
- optional re-admission (beyond the seed): a flagged j whose eps stays below
  ``readmit_below`` for ``readmit_after`` seconds is trusted again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import FIELDS, POS, SPD
from ..network.topology import Links, sum_by_receiver
from ..network.view import LinkView


@dataclass
class DetectionState:
    flagged: np.ndarray  # (B, E) j in M_i
    first_flag: np.ndarray  # (B, E) time of the first flag [s] (nan: never)
    epsilon: np.ndarray  # (B, E) |d_bar_i - gamma_ij| of the last step [m]
    calm: np.ndarray  # (B, E) time eps has stayed below readmit_below [s]


@dataclass(frozen=True)
class DetectionParams:
    """Algorithm 1's settings (see the module docstring)."""

    delta: float  # threshold on eps [m]
    mitigation: bool  # discard the information of flagged senders
    sequential: bool  # flag the worst neighbour first, then recompute the belief
    readmit_below: float | None  # [m] re-admit below this eps ... (None: never)
    readmit_after: float  # ... held for this long [s]
    dt: float  # step [s]


def per_receiver(x: np.ndarray, to_receiver: np.ndarray) -> np.ndarray:
    """Sum (B, E) link values into (B, N) receivers (to_receiver: (E, N), one 1 per row),
    each receiver's links in link order (network.topology.sum_by_receiver: batch-invariant,
    and the compiled engine's order)."""
    return sum_by_receiver(x, to_receiver.argmax(axis=1), to_receiver.shape[1])


def _belief(gamma, weight, active, to_receiver):
    w = weight * active
    with np.errstate(invalid="ignore", divide="ignore"):
        return per_receiver(w * gamma, to_receiver) / per_receiver(w, to_receiver)


def collaborative_detection(gamma: np.ndarray, weight: np.ndarray, can_flag: np.ndarray, receiver: np.ndarray,
                            to_receiver: np.ndarray, state: DetectionState, t: float,
                            params: DetectionParams) -> DetectionState:
    """One step of Algorithm 1 for every receiver at once.

    gamma: (B, E) the delay-compensated spacing error each receiver reads on each link [m];
    weight: (E,) or (B, E) a_ij (0: the link takes no part); can_flag: (E,) or (B, E) links
    that may be flagged (the leader's may not); receiver: (E,); to_receiver: (E, N) one-hot.
    Returns the new flags, first-flag times, eps [m] and re-admission clocks.
    """
    flagged = state.flagged.copy()
    first = state.first_flag.copy()
    active = ~flagged if params.mitigation else np.ones_like(flagged)
    belief = _belief(gamma, weight, active, to_receiver)
    eps = np.abs(belief[:, receiver] - gamma)
    candidates = (eps > params.delta) & can_flag & ~flagged
    if params.sequential and params.mitigation:
        while candidates.any():
            # Worst neighbour of each receiver first, then recompute the belief.
            worst = np.where(candidates, eps, -np.inf)
            best = np.full((worst.shape[0], to_receiver.shape[1]), -np.inf)
            np.maximum.at(best, (slice(None), receiver), worst)
            pick = candidates & (worst == best[:, receiver])
            flagged |= pick
            first = np.where(pick & np.isnan(first), t, first)
            belief = _belief(gamma, weight, ~flagged, to_receiver)
            eps = np.abs(belief[:, receiver] - gamma)
            candidates = (eps > params.delta) & can_flag & ~flagged
    else:
        flagged |= candidates
        first = np.where(candidates & np.isnan(first), t, first)
    calm = state.calm
    if params.readmit_below is not None:
        calm = np.where(flagged & (eps < params.readmit_below), calm + params.dt, 0.0)
        back = flagged & (calm >= params.readmit_after)
        flagged &= ~back
        calm = np.where(back, 0.0, calm)
    return DetectionState(flagged, first, eps, calm)


class ResilientConsensus:
    linear = False
    needs_radar = False
    link_records = ("epsilon", "flagged")
    name = "resilient-consensus"
    detector = "seed"

    def __init__(self, links: Links, d_const: np.ndarray, d_speed: np.ndarray, b: np.ndarray, k: np.ndarray,
                 dt: float, delta: float = 0.5, mitigation: bool = True, sequential: bool = False,
                 readmit_below: float | None = None, readmit_after: float = 1.0):
        """b: (N,) [1/s]; k: (E,) [1/s^2]; d_const, d_speed: spacing s_ij = d_const + d_speed v_i."""
        self.links, self.dt = links, dt
        self.d_const, self.d_speed = d_const, d_speed
        self.b, self.k = b, k
        self.params = DetectionParams(delta, mitigation, sequential, readmit_below, readmit_after, dt)
        self.delta, self.mitigation, self.sequential = delta, mitigation, sequential
        self.readmit_below, self.readmit_after = readmit_below, readmit_after
        rec, snd = links.receiver, links.sender
        leader_link = np.full(links.n, -1)
        leader_link[rec[snd == 0]] = np.flatnonzero(snd == 0)
        missing = np.flatnonzero(leader_link[1:] < 0) + 1
        if missing.size:
            raise ValueError(f"the resilient controller needs the leader's speed: vehicle(s) "
                             f"{', '.join(map(str, missing))} lack the link i <- 0")
        self.v0_link = np.maximum(leader_link, 0)[rec]  # (E,) the leader link of each link's receiver
        self.v0_vehicle = np.maximum(leader_link, 0)  # (N,)
        self.to_receiver = np.zeros((links.size, links.n))
        self.to_receiver[np.arange(links.size), rec] = 1.0
        self.can_flag = snd != 0

    def init(self, n_runs: int) -> DetectionState:
        E = self.links.size
        return DetectionState(np.zeros((n_runs, E), bool), np.full((n_runs, E), np.nan), np.zeros((n_runs, E)),
                              np.zeros((n_runs, E)))

    def link_values(self, state: DetectionState) -> np.ndarray:
        return np.stack([state.epsilon, state.flagged])

    def link_fields(self) -> np.ndarray:
        """(F, E) which payload fields the controller reads on each link (analysis/detection.py
        uses it to tell an attack that changes what the controller reads from one that does
        not): the law and Algorithm 1 read positions, and the leader's speed v0 on i <- 0."""
        reads = np.zeros((len(FIELDS), self.links.size), bool)
        reads[POS] = True
        reads[SPD, self.v0_link] = True
        return reads

    def detect(self, view: LinkView, sensors, gamma: np.ndarray, state):
        """Algorithm 1 as printed (``detector = "seed"``)."""
        return collaborative_detection(gamma, self.links.weight, self.can_flag, self.links.receiver,
                                       self.to_receiver, state, sensors.time, self.params)

    def step(self, view: LinkView, sensors, state: DetectionState):
        links = self.links
        rec = links.receiver
        own = sensors.own
        r_i, v_i = own[..., POS], own[..., SPD]
        tau = np.asarray(view.age)
        v0_links = view.sender[SPD][:, self.v0_link]  # (B, E)
        spacing = self.d_const + self.d_speed * v_i[:, rec]
        gamma = r_i[:, rec] - view.sender[POS] - spacing - tau * v0_links
        state = self.detect(view, sensors, gamma, state)
        flagged = state.flagged
        active = ~flagged if self.mitigation else np.ones_like(flagged)
        w = links.weight * active
        degree = per_receiver(w, self.to_receiver)
        with np.errstate(invalid="ignore", divide="ignore"):
            consensus = np.where(degree > 0, per_receiver(self.k * w * gamma, self.to_receiver) / degree, 0.0)
        v0 = view.sender[SPD][:, self.v0_vehicle]  # (B, N) leader speed known by each follower
        u = -self.b * (v_i - v0) - consensus
        u[:, 0] = 0.0
        return u, state
