"""Stale-information guard at the junction (docs/junction.md, "Stale-information guard"):
a member whose information about a conflicting vehicle that crosses before it is older than
the safe age, and that cannot prove from it that this vehicle has cleared the CA, stops
before the CA.

What i knows of j over link i <- j: j's beacon (x_j, v_j) generated age tau ago. j's speed
is >= 0 and it brakes at most |a_min,j|, so it has advanced since by at least

    d_min(v_j, tau) = v_j tau - |a_min,j| tau^2 / 2   if v_j >= |a_min,j| tau,
                      v_j^2 / (2 |a_min,j|)           otherwise                  (docs eq. J1)

and has certainly cleared the CA when x_j + d_min - L_j > inside_j (eq. J2). Its advance is
at most v_j tau + a_max,j tau^2 / 2: the spread a beacon leaves is (a_max,j + |a_min,j|)
tau^2 / 2, within the formation's margin m (one vehicle clearing, the next entering) while

    tau <= tau_safe,j = sqrt(2 m / (a_max,j + |a_min,j|))                        (eq. J3)

Older information, and no proof of clearance: once stopping at the line d = -x_i - stop_gap
ahead needs share |a_min,i| (v_i^2 >= 2 share |a_min,i| d), i brakes at the constant

    u_i <= -v_i^2 / (2 d)                                                         (eq. J4)

that stops it there (the buffer stop_gap absorbs the step), if it still can stop before
the CA (v_i^2 <= -2 |a_min,i| x_i); otherwise it is committed and goes on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .law import receiver_sums


@dataclass(frozen=True)
class StaleGuard:
    stop_gap: float = 1.0  # [m] the stop line before the CA entry
    share: float = 0.5  # [-] of |a_min|: braking starts when stopping at the line needs this much


def safe_age(margin: float, a_min: np.ndarray, a_max: np.ndarray) -> np.ndarray:
    """tau_safe of eq. J3 per vehicle [s]."""
    return np.sqrt(2.0 * margin / (a_max - a_min))


def least_advance(v: np.ndarray, age: np.ndarray, a_min: np.ndarray) -> np.ndarray:
    """d_min of eq. J1 [m] (a_min < 0)."""
    b = -a_min
    with np.errstate(invalid="ignore"):  # age inf before the first beacon: the stop distance
        running = v * age - 0.5 * b * age * age
    return np.where(v >= b * age, running, v * v / (2.0 * b))


@dataclass(frozen=True)
class GuardLinks:
    """What the guard reads of each link i <- j that no step changes: whether i's and j's
    routes conflict, and j's tau_safe, a_min, length and inside; (E,), or (B, E) where each
    run has its own vehicles."""

    conflicts: np.ndarray
    tau_safe: np.ndarray
    a_min: np.ndarray
    length: np.ndarray
    inside: np.ndarray

    @classmethod
    def of(cls, receiver, sender, conflicts, tau_safe, a_min, length, inside) -> "GuardLinks":
        """From the vehicles' tau_safe, a_min, length, inside (N,) and conflicts (N, N), or
        (B, N) and (B, N, N)."""
        return cls(conflicts[..., receiver, sender], *(a[..., sender] for a in (tau_safe, a_min, length, inside)))


def guard_commands(guard: StaleGuard, u, x, v, member, rank, view_x, view_v, age, receiver, sender,
                   links: GuardLinks, a_min):
    """The commands (B, N) with the guard's cap where it acts (eq. J4); arrays as in
    junction/crossing.py: x, v (B, N) relative to each CA entry; view_x, view_v, age (B, E);
    a_min the vehicles' (N,) or (B, N)."""
    rank_sender = rank[:, sender]
    before = (rank_sender >= 0) & (rank_sender < rank[:, receiver]) & member[:, receiver]
    stale = age > links.tau_safe
    cleared = view_x + least_advance(view_v, age, links.a_min) - links.length > links.inside
    waits_on = before & links.conflicts & stale & ~cleared  # (B, E)
    count = receiver_sums(waits_on, receiver, u.shape[1])
    d = np.maximum(-x - guard.stop_gap, 0.0)
    can_stop = v * v <= 2.0 * (-a_min) * np.maximum(-x, 0.0)  # before the CA itself: the line has a buffer
    # on or past the stopping profile: the constant deceleration that stops at the line
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.where(v * v >= 2.0 * guard.share * (-a_min) * d, -v * v / (2.0 * np.maximum(d, 1e-9)), np.inf)
    return np.where((count > 0) & (x < 0.0) & can_stop, np.minimum(u, cap), u)
