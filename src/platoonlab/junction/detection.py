"""Collaborative detection (Petrillo 2018 seed, Algorithm 1) in the virtual platoon's geometry.

The platoon's Algorithm 1 (:func:`platoonlab.control.resilient.collaborative_detection`)
carried over to the crossing (docs/junction.md, "Collaborative detection"). Member i reads
member j's beacon (x_j, generated tau_ij ago) and the virtual leader L (exact, no delay):

    gamma_ij(t) = x_i(t) - x_j(t - tau_ij) - x*_ij - tau_ij v*     (x*_ij = D_j - D_i)
    gamma_iL(t) = x_i(t) - (x_L(t) - D_i)

the seed's d_ij - tau_ij v0 with the spacing policy s_ij -> the slot offset x*_ij and the
leader's speed v0 -> the common speed v*. The belief d_bar_i averages gamma over the
virtual leader and the engaged, unflagged members; j is flagged when
eps_ij = |d_bar_i - gamma_ij| > delta. The virtual leader is never flagged.

Engagement (where the seed is silent): Algorithm 1 starts "platoon engaged" with M = {}.
A virtual platoon engages one member at a time, each joining away from its slot, so a
link i <- j enters the belief and the test only once its eps has stayed <= delta for
``engage_after`` seconds. Before that, eps_ij measures j's claimed distance to its slot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.resilient import DetectionParams, DetectionState, collaborative_detection
from ..network.topology import Links


@dataclass(frozen=True)
class CrossingDetection:
    """Settings of Algorithm 1 on the virtual platoon (``[detection]``)."""

    params: DetectionParams
    engage_after: float  # [s] eps <= delta this long before a link is tested


@dataclass
class CrossingDetectionState:
    algorithm: DetectionState  # over the E member links, then the N virtual-leader links
    engaged: np.ndarray  # (B, E) link i <- j takes part in Algorithm 1
    calm_steps: np.ndarray  # (B, E) consecutive steps with eps <= delta before engagement

    @property
    def flagged(self) -> np.ndarray:
        """(B, E) j in M_i for the member links."""
        return self.algorithm.flagged[:, :self.engaged.shape[1]]

    @property
    def epsilon(self) -> np.ndarray:
        """(B, E) eps_ij of the last step [m] (nan: i or j is not a member)."""
        return self.algorithm.epsilon[:, :self.engaged.shape[1]]


class VirtualPlatoonDetection:
    def __init__(self, links: Links, settings: CrossingDetection):
        self.links, self.settings = links, settings
        n = links.n
        # The virtual leader enters Algorithm 1 as N extra links i <- L, after the E member links.
        self.receiver = np.concatenate([links.receiver, np.arange(n)])
        self.engage_steps = max(1, math.ceil(settings.engage_after / settings.params.dt - 1e-9))

    def init(self, n_runs: int) -> CrossingDetectionState:
        size = self.links.size + self.links.n
        algorithm = DetectionState(np.zeros((n_runs, size), bool), np.full((n_runs, size), np.nan),
                                   np.zeros((n_runs, size)), np.zeros((n_runs, size)))
        E = self.links.size
        return CrossingDetectionState(algorithm, np.zeros((n_runs, E), bool), np.zeros((n_runs, E), int))

    def step(self, t: float, x: np.ndarray, x_beacon: np.ndarray, age: np.ndarray, member: np.ndarray,
             offset: np.ndarray, leader_x: np.ndarray, crossing_speed: float,
             state: CrossingDetectionState) -> CrossingDetectionState:
        """x, member, offset: (B, N) own position [m], membership, slot D [m]; x_beacon, age:
        (B, E) the beacons' positions [m] and information ages [s]; leader_x: (B,) [m]."""
        rec, snd = self.links.receiver, self.links.sender
        pair = member[:, rec] & member[:, snd]
        gamma = x[:, rec] - x_beacon - (offset[:, snd] - offset[:, rec]) - age * crossing_speed
        gamma_leader = x - (leader_x[:, None] - offset)
        # Zeros where a link takes no part: a nan (no virtual leader yet) would spread through the sums.
        gamma_all = np.concatenate([np.where(pair, gamma, 0.0), np.where(member, gamma_leader, 0.0)], axis=1)
        tested = pair & state.engaged
        weight = np.concatenate([tested, member], axis=1).astype(float)
        can_flag = np.concatenate([tested, np.zeros_like(member)], axis=1)
        algorithm = collaborative_detection(gamma_all, weight, can_flag, self.receiver, self.links.n,
                                            state.algorithm, t, self.settings.params)
        eps = algorithm.epsilon[:, :self.links.size]
        calm = pair & ~state.engaged & (eps <= self.settings.params.delta)
        calm_steps = np.where(calm, state.calm_steps + 1, 0)
        engaged = state.engaged | (calm_steps >= self.engage_steps)
        # Links outside the platoon have no eps (their gamma was zeroed): reported as nan.
        algorithm.epsilon = np.where(np.concatenate([pair, member], axis=1), algorithm.epsilon, np.nan)
        return CrossingDetectionState(algorithm, engaged, calm_steps)
