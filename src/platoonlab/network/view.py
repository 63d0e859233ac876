"""What each receiver knows about each neighbour, and how old it is (DESIGN.md §3).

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
    sender: np.ndarray  # (F, B, E) sender fields at t_gen
    own: np.ndarray  # (F, B, E) receiver's own fields at t_gen
    age: np.ndarray  # (B, E) information age [s]
