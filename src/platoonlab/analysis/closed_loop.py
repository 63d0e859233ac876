"""Closed-loop error dynamics of a platoon as a linear system with multiple delays.

Seed (Petrillo 2018, "Closed-loop Dynamics", eq. (1)): with the followers' errors
e_i = [r_i - r_0 - d_i0, v_i - v_0, a_i - a_0] stacked into x~ (3N),

    x~' = A_0 x~ + sum_l C_l x~(t - tau_l(t)) + sum_p C^_p x~(t - sigma_p(t)) + E~ w~,

where A_0 = blockdiag(A_i), C_l collects the leader links (tau_l in {tau_i0}) and C^_p the
links between followers (sigma_p in {tau_ij}): the link i <- j with weight alpha_ij and
gains k_ij adds -alpha_ij B_i k_ij^T at block (i, i) and, for j != 0, +alpha_ij B_i k_ij^T
at block (i, j). E~ = blockdiag([0, 0, 1]^T) puts w_i on a_i' ("Robustness w.r.t. External
Disturbances", eq. (2)).

How links share a delay function decides the number of delay terms (q + m):
- ``common``: every leader link has one delay tau_1(t), every follower link one sigma_1(t)
  (q, m <= 1), the seed's notation with one delay per kind;
- ``single``: one delay on every link (q + m = 1), the prescribed-delay mode;
- ``per-link``: each link its own delay (q + m = E), the most general and the largest LMIs.
A sum of C's sharing one delay is one delay term (the delayed states are the same).

The resilient controller (seed, "Resilient Cooperative Control Strategy") has its own
closed loop, see :func:`resilient_closed_loop`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..network.topology import Links

GROUPINGS = ("common", "single", "per-link")


@dataclass(frozen=True)
class DelayTerm:
    matrix: np.ndarray  # (3N, 3N) C_l or C^_p (or a sum of them sharing the delay)
    kind: str  # "leader" (a tau_l) or "neighbour" (a sigma_p)
    links: tuple[int, ...]  # link indices carrying this delay


@dataclass(frozen=True)
class ClosedLoop:
    A0: np.ndarray  # (n, n)
    terms: tuple[DelayTerm, ...]
    E: np.ndarray  # (n, N) disturbance input
    grouping: str = "common"

    @property
    def size(self) -> int:
        return int(self.A0.shape[0])

    @property
    def q(self) -> int:
        return sum(t.kind == "leader" for t in self.terms)

    @property
    def m(self) -> int:
        return sum(t.kind == "neighbour" for t in self.terms)

    @property
    def F(self) -> np.ndarray:
        """The delay-free closed loop A_0 + sum C_l + sum C^_p (the F(t) of Theorems 1-2)."""
        return self.A0 + sum((t.matrix for t in self.terms), np.zeros_like(self.A0))

    def delay_free_abscissa(self) -> float:
        return float(np.linalg.eigvals(self.F).real.max())


def _lag_blocks(lag: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    A, B = [], []
    for T in lag:
        A.append(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / T]]))
        B.append(np.array([0.0, 0.0, 1.0 / T]))
    return A, B


def _group(terms: list[DelayTerm], grouping: str, n: int) -> tuple[DelayTerm, ...]:
    if grouping == "per-link":
        return tuple(terms)
    if grouping == "single":
        groups = [terms]  # one delay on every link: the seed's tau_1 if any leader link (q = 1)
    else:
        groups = [[t for t in terms if t.kind == kind] for kind in ("leader", "neighbour")]
    grouped = []
    for mine in groups:
        if mine:
            kind = "leader" if any(t.kind == "leader" for t in mine) else "neighbour"
            grouped.append(DelayTerm(sum((t.matrix for t in mine), np.zeros((n, n))), kind,
                                     tuple(i for t in mine for i in t.links)))
    return tuple(grouped)


def consensus_closed_loop(links: Links, lag: np.ndarray, gains: np.ndarray, grouping: str = "common") -> ClosedLoop:
    """The adaptive-sync / linear-consensus protocol at fixed gains.

    links: the topology (vehicle 0 the leader); lag: (N+1,) engine lags T_i [s];
    gains: (E, 3) (rho, beta, gamma) per link, or (3,) for every link.
    """
    if grouping not in GROUPINGS:
        raise ValueError(f"grouping must be one of {GROUPINGS}")
    gains = np.broadcast_to(np.asarray(gains, dtype=float), (links.size, 3))
    followers = links.n - 1
    n = 3 * followers
    A_blocks, B_blocks = _lag_blocks(np.asarray(lag, dtype=float)[1:])
    A0 = np.zeros((n, n))
    E = np.zeros((n, followers))
    for r in range(followers):
        A0[3 * r:3 * r + 3, 3 * r:3 * r + 3] = A_blocks[r]
        E[3 * r + 2, r] = 1.0
    terms = []
    for e in range(links.size):
        i, j, alpha = int(links.receiver[e]), int(links.sender[e]), float(links.weight[e])
        if i == 0:
            continue  # the leader does not listen
        r = i - 1
        block = alpha * np.outer(B_blocks[r], gains[e])
        C = np.zeros((n, n))
        C[3 * r:3 * r + 3, 3 * r:3 * r + 3] -= block
        if j != 0:
            C[3 * r:3 * r + 3, 3 * (j - 1):3 * (j - 1) + 3] += block
        terms.append(DelayTerm(C, "leader" if j == 0 else "neighbour", (e,)))
    return ClosedLoop(A0, _group(terms, grouping, n), E, grouping)


def resilient_closed_loop(links: Links, lag: np.ndarray, b: np.ndarray, k: np.ndarray,
                          grouping: str = "common") -> ClosedLoop:
    """The resilient law with constant spacing and a constant-speed leader, no attack.

    u_i = -b_i (v_i - v0) - (1/Delta_i) sum_j k_ij alpha_ij (d_ij(t) - tau_ij v0) with
    d_ij = r_i(t) - r_j(t - tau_ij) - s_ij: with r_0(t - tau) = r_0(t) - tau v0 the age
    compensation makes it u_i = -b_i e_i,v - (1/Delta_i) sum_j k_ij alpha_ij (e_i,r(t) - e_j,r(t - tau_ij))
    (e_0 = 0): the own position enters undelayed (A_0), the neighbours' delayed (A_p); the
    leader link carries no delayed term. The state keeps the engine lag (3N; the seed's
    Theorem 3 is stated for 2N double integrators).
    """
    if grouping not in GROUPINGS:
        raise ValueError(f"grouping must be one of {GROUPINGS}")
    followers = links.n - 1
    n = 3 * followers
    k = np.broadcast_to(np.asarray(k, dtype=float), (links.size,))
    b = np.broadcast_to(np.asarray(b, dtype=float), (links.n,))
    A_blocks, B_blocks = _lag_blocks(np.asarray(lag, dtype=float)[1:])
    delta = np.zeros(links.n)
    np.add.at(delta, links.receiver, links.weight)
    A0 = np.zeros((n, n))
    E = np.zeros((n, followers))
    for r in range(followers):
        A0[3 * r:3 * r + 3, 3 * r:3 * r + 3] = A_blocks[r]
        A0[3 * r:3 * r + 3, 3 * r + 1] -= b[r + 1] * B_blocks[r]
        E[3 * r + 2, r] = 1.0
    terms = []
    for e in range(links.size):
        i, j = int(links.receiver[e]), int(links.sender[e])
        if i == 0:
            continue
        r = i - 1
        w = k[e] * links.weight[e] / delta[i]
        A0[3 * r:3 * r + 3, 3 * r] -= w * B_blocks[r]
        if j != 0:
            C = np.zeros((n, n))
            C[3 * r:3 * r + 3, 3 * (j - 1)] += w * B_blocks[r]
            terms.append(DelayTerm(C, "neighbour", (e,)))
    return ClosedLoop(A0, _group(terms, grouping, n), E, grouping)


def box_vertices(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The 8 corners of a (rho, beta, gamma) box, each applied to every link at once, (8, E, 3).

    low, high: (E, 3). A corner takes each gain component at its low or high value on
    every link together: certifying all 8 covers gains moving within the box together, not
    each link's gains varying independently (that would need 2^(3E) vertices).
    """
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    corners = []
    for mask in range(8):
        pick = np.array([(mask >> c) & 1 for c in range(3)], dtype=bool)
        corners.append(np.where(pick[None, :], high, low))
    return np.array(corners)
