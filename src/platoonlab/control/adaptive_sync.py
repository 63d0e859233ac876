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

The law is written once, as the scalar kernels of :mod:`.adaptive_kernels`; the class
here holds its settings, and its ``step`` (the numpy engine's protocol) runs them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.jitable import FirstTypes, kernel_module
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
        self._packed: dict[int, tuple] = {}  # the kernels' arrays (adaptive_kernels.pack), per run count

    def init(self, n_runs: int) -> AdaptiveSyncState:
        return AdaptiveSyncState(gains=np.repeat(self.initial_gains[:, None, :], n_runs, axis=1))

    def link_values(self, state: AdaptiveSyncState) -> np.ndarray:
        """The recorded per-link quantities (len(link_records), B, E)."""
        return state.gains

    def step(self, view: LinkView, sensors, state: AdaptiveSyncState):
        """The kernels' terms (adaptive_kernels.command_runs) for every run, on copies. Only
        delayed information is used: ``sensors`` (own state now, radar) are not."""
        adaptive_kernels = kernel_module("platoonlab.control.adaptive_kernels")
        n_runs = state.gains.shape[1]
        packed = self._packed.get(n_runs)
        if packed is None:
            packed = self._packed[n_runs] = adaptive_kernels.pack(self, n_runs)
            self._command = FirstTypes(adaptive_kernels.command_runs)
        np.copyto(packed.gains, state.gains.transpose(1, 0, 2))
        u = np.zeros((n_runs, self.links.n))
        E = self.links.size
        self._command(packed, np.ascontiguousarray(np.moveaxis(view.sender, 0, -1)),
                      np.ascontiguousarray(np.moveaxis(view.own, 0, -1)), np.arange(E, dtype=np.uint64), np.array([E]), u)
        return u, AdaptiveSyncState(gains=np.ascontiguousarray(packed.gains.transpose(1, 0, 2)))
