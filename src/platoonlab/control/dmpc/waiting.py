"""The waiting mechanism of Yan et al. 2020 (Section 3, Assumption 4, Remark 4, Figure 1,
Algorithm 1), driven by the information the network actually delivered.

The followers optimize together at the instants k_0 = 0, k_{r+1} = k_r + (1 + n_{k_r}) T.
A link i <- j holds round r's information once its freshest delivered beacon was
generated after the sender had it: at or after k_r for the leader (its plan is its state),
after k_r for a follower (x*_j(.|k_r) is computed at step k_r and goes out with the
beacons of the steps that follow). With the generation step g_ij(t) of the freshest
beacon, i.e. the information age tau_ij(t) = t - g_ij(t) dt, the link is fresh at t when

    tau_ij(t) <= t - k_r          (leader),        tau_ij(t) < t - k_r       (followers).

At the control instants t = k_r + (1 + n) T, n = 0, 1, ..., follower i is ready once all
its links are fresh (n^i_k: the first such n); the next round starts at the first n at
which every follower is ready, n_k = max_i n^i_k (the paper's synchronization), or at
n = N - 1 at the latest (Assumption 4: the stored plan u*(k + p | k), p = 0..N-1, runs
out). A link still not fresh then is *stale*: its receiver shifts the freshest trajectory
it holds once more.
"""

from __future__ import annotations

import numpy as np


def generation_steps(view, k: int, dt: float) -> np.ndarray:
    """g_ij (B, E): the generation step of each link's freshest information.

    Beacon mode gives it; in prescribed-delay mode it is k - tau / dt rounded down (the
    information of a fractional age is read between two steps; the plans are those of the
    earlier one)."""
    gen = getattr(view, "gen_step", None)
    if gen is not None:
        return np.asarray(gen, dtype=np.int64)
    return np.maximum(np.floor(k - np.asarray(view.age) / dt + 1e-9), 0).astype(np.int64)


def fresh_links(gen: np.ndarray, round_step: np.ndarray, from_leader: np.ndarray) -> np.ndarray:
    """(B, E): does link e hold the information of the round that started at round_step (B,)?"""
    need = round_step[:, None] + np.where(from_leader, 0, 1)
    return gen >= need


def ready_followers(fresh: np.ndarray, receiver_matrix: np.ndarray) -> np.ndarray:
    """(B, N): every link of follower i fresh. receiver_matrix (E, N) is 1 where e's receiver is i."""
    missing = (~fresh).astype(np.int64) @ receiver_matrix.astype(np.int64)
    return missing == 0
