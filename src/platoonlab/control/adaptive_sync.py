"""Adaptive synchronization protocol (Petrillo 2018 seed, "Safe leader-Tracking").

For follower i over its neighbours j (alpha_ij > 0), with every quantity read at
t - tau_ij(t) (the generation time of the freshest information from j):

    u_i = - sum_j alpha_ij k_ij(t)^T [ r_i - r_j - d_ij ;  v_i - v_j ;  a_i - a_j ]

    k_ij = (rho_ij, beta_ij, gamma_ij):
        rho_ij'   = zeta_ij,1 (r_i - r_j - d_ij)^2
        beta_ij'  = zeta_ij,2 (v_i - v_j)^2
        gamma_ij' = zeta_ij,3 (a_i - a_j)^2

integrated by forward Euler on the simulation step (the delayed errors are constant
between beacon arrivals, where Euler is exact). With ``adaptive = False`` the gains stay
at their initial values: the same law as a linear consensus baseline with fixed gains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import ACC, POS, SPD
from ..network.topology import Links
from ..network.view import LinkView


@dataclass
class AdaptiveSyncState:
    gains: np.ndarray  # (3, B, E): rho [1/s^2], beta [1/s], gamma [-]


class AdaptiveSync:
    """u (B, N) from the link view; row 0 (leader) is left at 0 for the leader law."""

    linear = False
    link_records = ("rho", "beta", "gamma")
    needs_radar = False

    def __init__(self, links: Links, d_const: np.ndarray, d_speed: np.ndarray, initial_gains: np.ndarray,
                 zeta: np.ndarray, dt: float, adaptive: bool = True):
        """initial_gains, zeta: (3, E) per link; d_const [m], d_speed [s] per link (E,)."""
        self.links = links
        self.d_const = d_const
        self.d_speed = d_speed
        self.speed_dependent = bool(np.any(d_speed))
        self.initial_gains = np.asarray(initial_gains, dtype=float)
        self.zeta_dt = np.asarray(zeta, dtype=float)[:, None, :] * dt  # (3, 1, E)
        self.adaptive = adaptive
        self.linear = not adaptive
        self.name = "adaptive-sync" if adaptive else "linear-consensus"
        self.neg_weight = -links.weight  # (E,) the -alpha_ij of the law

    def init(self, n_runs: int) -> AdaptiveSyncState:
        return AdaptiveSyncState(gains=np.repeat(self.initial_gains[:, None, :], n_runs, axis=1))

    def errors(self, view: LinkView) -> np.ndarray:
        """Delayed errors (3, B, E): position (minus d_ij), speed, acceleration."""
        err = view.own[POS:ACC + 1] - view.sender[POS:ACC + 1]
        if self.speed_dependent:
            err[POS] -= self.d_const + self.d_speed * view.own[SPD]
        else:
            err[POS] -= self.d_const
        return err

    def link_values(self, state: AdaptiveSyncState) -> np.ndarray:
        """The recorded per-link quantities (len(link_records), B, E)."""
        return state.gains

    def step(self, view: LinkView, sensors, state: AdaptiveSyncState):
        """Only delayed information is used: ``sensors`` (own state now, radar) are not."""
        err = self.errors(view)
        gains = state.gains
        # k_ij^T e_ij summed over f in order, then -alpha_ij times it summed over each
        # receiver's links in link order (Links.receiver_sum): batch-size independent.
        dot = (gains[0] * err[0] + gains[1] * err[1]) + gains[2] * err[2]
        u = self.links.receiver_sum(dot * self.neg_weight)
        if self.adaptive:
            gains = gains + self.zeta_dt * err * err
        return u, AdaptiveSyncState(gains=gains)
