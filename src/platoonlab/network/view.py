"""What each receiver knows about each neighbour, and how old it is (the information model
of docs/architecture.md).

For every link e (receiver <- sender) and run b the view holds the sender's state at
the generation time t_gen of the freshest information, the receiver's own state at that
same instant (the seed's adaptive law needs r_i(t - tau_ij) - r_j(t - tau_ij)), and the
information age tau_ij(t) = t - t_gen. Both the beacon network and the prescribed-delay
mode produce this same view; controllers read nothing else from the network.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class LinkView:
    sender: np.ndarray  # (F, B, E) sender fields at t_gen (F = position, speed, acceleration, control)
    own: np.ndarray  # (F, B, E) receiver's own fields at t_gen
    age: np.ndarray  # (B, E) information age [s]

    def age_into(self, out: np.ndarray) -> None:
        out[...] = self.age


class BeaconView(LinkView):
    """A view whose age is computed only when read: t - t_gen from the generation steps."""

    def __init__(self, sender: np.ndarray, own: np.ndarray, gen_step: np.ndarray, dt: float):
        self.sender, self.own, self.gen_step, self.dt = sender, own, gen_step, dt
        self.step = 0

    @property
    def age(self) -> np.ndarray:
        return (self.step - self.gen_step) * self.dt

    def age_into(self, out: np.ndarray) -> None:
        np.subtract(self.step, self.gen_step, out=out)
        out *= self.dt
