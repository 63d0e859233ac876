"""Spacing policies: the desired distance d_ij between the fronts of vehicles i and j.

Positions r_i are front bumpers, vehicle 0 leads, and vehicle i's desired gap to its
predecessor (bumper to bumper) is s_i. The seed's objective r_i - r_j - d_ij -> 0 then
needs, for j ahead of i (j < i),

    d_ij = -sum_{k=j+1..i} (L_{k-1} + s_k),          and d_ji = -d_ij.

- constant distance (the seed's): s_k = s0 [m];
- constant time headway: s_k = s0 + h v_k. A vehicle only knows its own speed, so
  receiver i uses s_k = s0 + h v_i for every k between it and j: exact at the steady
  state every controller aims for (all speeds equal), and the usual local form of the
  policy (for the predecessor link it is the standard s0 + h v_i).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..network.topology import Links


@dataclass(frozen=True)
class SpacingPolicy:
    standstill: float  # s0 [m]
    headway: float = 0.0  # h [s]; 0 = constant distance

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        """Desired bumper-to-bumper gap s_i [m] of each follower at its speed v_i."""
        return self.standstill + self.headway * speed

    def link_terms(self, links: Links, length: np.ndarray):
        """Return (d_const (E,), d_speed (E,)) with d_ij = d_const + d_speed * v_i [m]."""
        offset = np.concatenate([[0.0], np.cumsum(length[:-1] + self.standstill)])  # front of i behind leader
        d_const = offset[links.sender] - offset[links.receiver]
        d_speed = -self.headway * (links.receiver - links.sender).astype(float)
        return d_const, d_speed
