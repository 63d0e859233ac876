"""Communication topologies as weighted adjacency matrices alpha[i, j] (i receives from j).

Node 0 is the leader. The seed's four topologies ("Numerical Analysis"):

- L-P-F  leader-predecessor-follower: i <- 0 and i <- i-1
- P-F    predecessor-follower: i <- i-1
- B-L-F  bidirectional-leader-follower: i <- 0, i <- i-1 and i <- i+1
- BR     broadcast: i <- every other vehicle

Theorem 1 assumes node 0 globally reachable (a directed path 0 -> i for every i); a
topology without it is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..core.errors import InputError

TOPOLOGIES = ("lpf", "pf", "blf", "br", "custom")


@dataclass(frozen=True)
class Links:
    """The directed links of a topology as flat edge arrays, shape (E,) each.

    receiver[e] <- sender[e] with weight[e] = alpha[receiver, sender] > 0.
    """

    n: int
    receiver: np.ndarray
    sender: np.ndarray
    weight: np.ndarray

    @classmethod
    def from_adjacency(cls, alpha: np.ndarray) -> "Links":
        receiver, sender = np.nonzero(alpha)
        return cls(n=alpha.shape[0], receiver=receiver, sender=sender, weight=alpha[receiver, sender])

    @property
    def size(self) -> int:
        return int(self.receiver.size)

    def adjacency(self) -> np.ndarray:
        alpha = np.zeros((self.n, self.n))
        alpha[self.receiver, self.sender] = self.weight
        return alpha

    def receiver_sum(self, values: np.ndarray) -> np.ndarray:
        """Sum of per-link values over each receiver's links, (..., E) -> (..., N); see
        :func:`sum_by_receiver`."""
        return sum_by_receiver(values, self.receiver, self.n)

    def index(self, receiver: int, sender: int) -> int:
        hit = np.flatnonzero((self.receiver == receiver) & (self.sender == sender))
        if hit.size == 0:
            raise KeyError((receiver, sender))
        return int(hit[0])


def sum_by_receiver(values: np.ndarray, receiver: np.ndarray, n: int) -> np.ndarray:
    """Sum per-link values (..., E) into their receivers (..., n).

    Each receiver's sum runs over its links in link order, left to right from 0.0: one
    defined floating-point order, the same for every batch size and in both engines (a
    matrix product would leave the order, and fused multiply-adds, to BLAS). Receivers
    without links get 0.0.
    """
    out = np.zeros(values.shape[:-1] + (n,))
    for links, receivers in _receiver_slots(np.asarray(receiver, dtype=np.int64).tobytes()):
        out[..., receivers] += values[..., links]
    return out


@lru_cache(maxsize=64)
def _receiver_slots(receiver_bytes: bytes) -> list[tuple[np.ndarray, np.ndarray]]:
    """Slot s: the s-th link (in link order) of every receiver that has one, with its
    receiver; within a slot no receiver repeats, so one fancy-indexed add per slot."""
    receiver = np.frombuffer(receiver_bytes, dtype=np.int64)
    order = np.argsort(receiver, kind="stable")
    rec = receiver[order]
    first = np.searchsorted(rec, rec)  # position of each receiver's first link
    slot = np.arange(rec.size) - first
    return [(order[slot == s], rec[slot == s]) for s in range(int(slot.max(initial=-1)) + 1)]


def adjacency(kind: str, n_vehicles: int, weight: float = 1.0, matrix=None, field: str = "topology") -> np.ndarray:
    """Weighted adjacency (N, N) of a named topology; ``matrix`` for ``custom``."""
    n = n_vehicles
    alpha = np.zeros((n, n))
    followers = np.arange(1, n)
    if kind == "custom":
        if matrix is None:
            raise InputError("a custom topology needs 'matrix'", field=f"{field}.matrix")
        alpha = np.asarray(matrix, dtype=float)
        if alpha.shape != (n, n):
            raise InputError(f"must be {n}x{n} for {n} vehicles (got {alpha.shape[0]}x{alpha.shape[1] if alpha.ndim > 1 else 1})",
                             field=f"{field}.matrix")
        if np.any(alpha < 0) or not np.all(np.isfinite(alpha)):
            raise InputError("weights must be finite and >= 0", field=f"{field}.matrix")
        if np.any(np.diag(alpha) != 0):
            raise InputError("self-loops (diagonal entries) must be 0", field=f"{field}.matrix")
        if np.any(alpha[0] != 0):
            raise InputError("the leader (row 0) receives nothing: row 0 must be zero", field=f"{field}.matrix")
    elif kind == "lpf":
        alpha[followers, 0] = weight
        alpha[followers, followers - 1] = weight
    elif kind == "pf":
        alpha[followers, followers - 1] = weight
    elif kind == "blf":
        alpha[followers, 0] = weight
        alpha[followers, followers - 1] = weight
        back = followers[:-1]
        alpha[back, back + 1] = weight
    elif kind == "br":
        alpha[1:, :] = weight
        np.fill_diagonal(alpha, 0.0)
    else:
        raise InputError(f"unknown topology {kind!r}; expected one of {', '.join(TOPOLOGIES)}", field=f"{field}.type")
    check_leader_reachable(alpha, field=field)
    return alpha


def check_leader_reachable(alpha: np.ndarray, field: str = "topology") -> None:
    """Refuse a topology in which some follower has no directed path from the leader."""
    n = alpha.shape[0]
    reached = np.zeros(n, dtype=bool)
    reached[0] = True
    frontier = [0]
    while frontier:
        j = frontier.pop()
        for i in np.flatnonzero(alpha[:, j] > 0):
            if not reached[i]:
                reached[i] = True
                frontier.append(int(i))
    if not reached.all():
        missing = ", ".join(str(i) for i in np.flatnonzero(~reached))
        raise InputError(f"the leader (node 0) is not globally reachable: no path to vehicle(s) {missing}",
                         field=field)
