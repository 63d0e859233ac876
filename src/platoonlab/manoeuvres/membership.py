"""Formations: who follows whom, per run, as versions written on events (docs/manoeuvres.md).

A formation is the road's (pred, lead) arrays: pred[i] the vehicle i follows (-1 for a
platoon leader or a vehicle outside any platoon), lead[i] its platoon's leader (i itself
for a leader, -1 outside). Version v of run b is kept in ``pred[b, v]``, ``lead[b, v]``;
the committing vehicle writes v + 1 = top[b] + 1, and each vehicle reads its own row of
the version it knows.
"""

from __future__ import annotations

import numpy as np


class FormationTable:
    def __init__(self, n_runs: int, pred0: np.ndarray, lead0: np.ndarray, versions: int):
        n = pred0.size
        self.pred = np.full((n_runs, versions, n), -1, np.int64)
        self.lead = np.full((n_runs, versions, n), -1, np.int64)
        self.pred[:, 0], self.lead[:, 0] = pred0, lead0
        self.top = np.zeros(n_runs, np.int64)

    def of(self, b: int, version: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        v = self.top[b] if version is None else version
        return self.pred[b, v].copy(), self.lead[b, v].copy()

    def commit(self, b: int, pred: np.ndarray, lead: np.ndarray) -> int:
        """Write the next version of run b (after checking it); returns its number."""
        check(pred, lead)
        v = self.top[b] + 1
        if v >= self.pred.shape[1]:
            raise RuntimeError(f"run {b}: more formation versions than the table holds ({self.pred.shape[1]})")
        self.pred[b, v], self.lead[b, v] = pred, lead
        self.top[b] = v
        return int(v)

    def rows(self, version: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, N) pred and lead of each vehicle as it knows them (its own row of its version)."""
        runs = np.arange(version.shape[0])[:, None]
        veh = np.arange(version.shape[1])[None, :]
        return self.pred[runs, version, veh], self.lead[runs, version, veh]


def members(pred: np.ndarray, lead: np.ndarray, leader: int) -> list[int]:
    """The platoon of ``leader`` in order, front to back, following the pred chain."""
    order = [leader]
    while True:
        behind = np.flatnonzero((pred == order[-1]) & (lead == leader))
        if behind.size == 0:
            return order
        order.append(int(behind[0]))


def check(pred: np.ndarray, lead: np.ndarray) -> None:
    """A formation is consistent: every platoon is one chain from its leader (no vehicle
    followed by two, no cycle), pred and lead agree, outside vehicles have neither."""
    n = pred.size
    for i in range(n):
        if lead[i] == -1:
            if pred[i] != -1:
                raise ValueError(f"vehicle {i} follows {pred[i]} but belongs to no platoon")
        elif lead[i] == i:
            if pred[i] != -1:
                raise ValueError(f"leader {i} follows {pred[i]}")
        else:
            if pred[i] < 0 or lead[pred[i]] != lead[i]:
                raise ValueError(f"vehicle {i} of platoon {lead[i]} follows {pred[i]}, not of its platoon")
        if np.count_nonzero(pred == i) > 1:
            raise ValueError(f"vehicle {i} is followed by {np.flatnonzero(pred == i).tolist()}")
    for leader in np.unique(lead[lead >= 0]):
        chain = members(pred, lead, int(leader))
        if len(chain) != np.count_nonzero(lead == leader):
            raise ValueError(f"platoon {leader} is not one chain from its leader")


def join_back(pred: np.ndarray, lead: np.ndarray, joiner: int, leader: int) -> tuple[np.ndarray, np.ndarray]:
    """The joiner behind the last member of ``leader``'s platoon."""
    pred, lead = pred.copy(), lead.copy()
    pred[joiner], lead[joiner] = members(pred, lead, leader)[-1], leader
    return pred, lead


def join_middle(pred: np.ndarray, lead: np.ndarray, joiner: int, behind: int) -> tuple[np.ndarray, np.ndarray]:
    """The joiner between ``behind`` and its follower (who now follows the joiner)."""
    pred, lead = pred.copy(), lead.copy()
    pred[(pred == behind) & (lead == lead[behind])] = joiner
    pred[joiner], lead[joiner] = behind, lead[behind]
    return pred, lead


def leave(pred: np.ndarray, lead: np.ndarray, leaver: int) -> tuple[np.ndarray, np.ndarray]:
    """The leaver's follower now follows the leaver's predecessor; the leaver is outside."""
    pred, lead = pred.copy(), lead.copy()
    pred[(pred == leaver) & (lead == lead[leaver])] = pred[leaver]
    pred[leaver], lead[leaver] = -1, -1
    return pred, lead


def split(pred: np.ndarray, lead: np.ndarray, at: int) -> tuple[np.ndarray, np.ndarray]:
    """``at`` leads itself and every member behind it."""
    pred, lead = pred.copy(), lead.copy()
    chain = members(pred, lead, int(lead[at]))
    behind = chain[chain.index(at):]
    lead[behind] = at
    pred[at] = -1
    return pred, lead


def merge(pred: np.ndarray, lead: np.ndarray, rear: int, leader: int) -> tuple[np.ndarray, np.ndarray]:
    """The platoon led by ``rear`` behind the last member of ``leader``'s, as one platoon of
    ``leader`` (PLEXE MergeAtBack's new formation: the front's, then the rear's in order)."""
    pred, lead = pred.copy(), lead.copy()
    last = members(pred, lead, leader)[-1]
    lead[lead == rear] = leader
    pred[rear] = last
    return pred, lead
