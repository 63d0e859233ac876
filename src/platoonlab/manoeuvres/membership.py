"""Formations: who follows whom, per run, as versions written on events (docs/manoeuvres.md).

A formation is the road's (pred, lead) arrays: pred[i] the vehicle i follows (-1 for a
platoon leader or a vehicle outside any platoon), lead[i] its platoon's leader (i itself
for a leader, -1 outside). Version v of run b is kept in ``pred[b, v]``, ``lead[b, v]``;
the committing vehicle writes v + 1 = top[b] + 1, and each vehicle reads its own row of
the version it knows.

The operations are scalar kernels on one formation, in place, that the compiled
supervisor (protocol.py) calls; the functions at the end return changed copies.
"""

from __future__ import annotations

import numpy as np

from ..core.kernels import kernel

# What check() finds wrong: (code, i, j) of formation_fault.
FINE, OUTSIDE_FOLLOWS, LEADER_FOLLOWS, FOLLOWS_STRANGER, FOLLOWED_TWICE, NOT_ONE_CHAIN = range(6)


class FormationTable:
    def __init__(self, n_runs: int, pred0: np.ndarray, lead0: np.ndarray, versions: int):
        n = pred0.size
        self.pred = np.full((n_runs, versions, n), -1, np.int64)
        self.lead = np.full((n_runs, versions, n), -1, np.int64)
        self.pred[:, 0], self.lead[:, 0] = pred0, lead0
        self.top = np.zeros(n_runs, np.int64)

    def rows(self, version: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, N) pred and lead of each vehicle as it knows them (its own row of its version)."""
        runs = np.arange(version.shape[0])[:, None]
        veh = np.arange(version.shape[1])[None, :]
        return self.pred[runs, version, veh], self.lead[runs, version, veh]


@kernel
def follower_in(pred, lead, vehicle, platoon):
    """The vehicle of ``platoon`` (its leader) that follows ``vehicle`` (the lowest index), -1 if none."""
    for j in range(pred.size):
        if pred[j] == vehicle and lead[j] == platoon:
            return j
    return -1


@kernel
def follower(pred, lead, vehicle):
    """The vehicle that follows ``vehicle`` in its own platoon, -1 if none."""
    return follower_in(pred, lead, vehicle, lead[vehicle])


@kernel
def last_member(pred, lead, leader):
    """The last vehicle of ``leader``'s platoon, following the pred chain."""
    last = leader
    behind = follower_in(pred, lead, last, leader)
    while behind >= 0:
        last = behind
        behind = follower_in(pred, lead, last, leader)
    return last


@kernel
def size_of(pred, lead, leader):
    """Vehicles in ``leader``'s chain."""
    count = 1
    behind = follower_in(pred, lead, leader, leader)
    while behind >= 0:
        count += 1
        behind = follower_in(pred, lead, behind, leader)
    return count


@kernel
def join_back_into(pred, lead, joiner, leader):
    """The joiner behind the last member of ``leader``'s platoon."""
    pred[joiner] = last_member(pred, lead, leader)
    lead[joiner] = leader


@kernel
def join_middle_into(pred, lead, joiner, behind):
    """The joiner between ``behind`` and its follower (who now follows the joiner)."""
    platoon = lead[behind]
    for j in range(pred.size):
        if pred[j] == behind and lead[j] == platoon:
            pred[j] = joiner
    pred[joiner], lead[joiner] = behind, platoon


@kernel
def leave_into(pred, lead, leaver):
    """The leaver's follower now follows the leaver's predecessor; the leaver is outside."""
    ahead, platoon = pred[leaver], lead[leaver]
    for j in range(pred.size):
        if pred[j] == leaver and lead[j] == platoon:
            pred[j] = ahead
    pred[leaver], lead[leaver] = -1, -1


@kernel
def split_into(pred, lead, at):
    """``at`` leads itself and every member behind it."""
    platoon, x = lead[at], at
    while x >= 0:
        behind = follower_in(pred, lead, x, platoon)
        lead[x] = at
        x = behind
    pred[at] = -1


@kernel
def merge_into(pred, lead, rear, leader):
    """The platoon led by ``rear`` behind the last member of ``leader``'s, as one platoon of
    ``leader`` (PLEXE MergeAtBack's new formation: the front's, then the rear's in order)."""
    last = last_member(pred, lead, leader)
    for j in range(lead.size):
        if lead[j] == rear:
            lead[j] = leader
    pred[rear] = last


@kernel
def formation_fault(pred, lead):
    """(code, i, j) of the first inconsistency (FINE, 0, 0 if none): every platoon is one
    chain from its leader (no vehicle followed by two, no cycle), pred and lead agree,
    outside vehicles have neither."""
    n = pred.size
    for i in range(n):
        if lead[i] == -1:
            if pred[i] != -1:
                return OUTSIDE_FOLLOWS, i, pred[i]
        elif lead[i] == i:
            if pred[i] != -1:
                return LEADER_FOLLOWS, i, pred[i]
        elif pred[i] < 0 or lead[pred[i]] != lead[i]:
            return FOLLOWS_STRANGER, i, pred[i]
        count = 0
        for j in range(n):
            count += pred[j] == i
        if count > 1:
            return FOLLOWED_TWICE, i, 0
    for leader in range(n):  # every platoon named in lead, in order
        members = 0
        for j in range(n):
            members += lead[j] == leader
        if members == 0:
            continue
        # A chain longer than the platoon is a cycle: stop counting there.
        chain = 1
        behind = follower_in(pred, lead, leader, leader)
        while behind >= 0 and chain <= members:
            chain += 1
            behind = follower_in(pred, lead, behind, leader)
        if chain != members:
            return NOT_ONE_CHAIN, leader, 0
    return FINE, 0, 0


@kernel
def _fault(pred, lead):
    return formation_fault(pred, lead)


def members(pred: np.ndarray, lead: np.ndarray, leader: int) -> list[int]:
    """The platoon of ``leader`` in order, front to back, following the pred chain."""
    order = [leader]
    while (behind := _follower(np.asarray(pred, np.int64), np.asarray(lead, np.int64), order[-1], leader)) >= 0:
        order.append(behind)
    return order


@kernel
def _follower(pred, lead, vehicle, platoon):
    return follower_in(pred, lead, vehicle, platoon)


def check(pred: np.ndarray, lead: np.ndarray) -> None:
    """:func:`formation_fault` as a ValueError naming the vehicle."""
    pred, lead = np.asarray(pred, np.int64), np.asarray(lead, np.int64)
    code, i, j = _fault(pred, lead)
    if code == OUTSIDE_FOLLOWS:
        raise ValueError(f"vehicle {i} follows {j} but belongs to no platoon")
    if code == LEADER_FOLLOWS:
        raise ValueError(f"leader {i} follows {j}")
    if code == FOLLOWS_STRANGER:
        raise ValueError(f"vehicle {i} of platoon {lead[i]} follows {j}, not of its platoon")
    if code == FOLLOWED_TWICE:
        raise ValueError(f"vehicle {i} is followed by {np.flatnonzero(pred == i).tolist()}")
    if code == NOT_ONE_CHAIN:
        raise ValueError(f"platoon {i} is not one chain from its leader")


@kernel
def _join_back(pred, lead, joiner, leader):
    join_back_into(pred, lead, joiner, leader)


@kernel
def _join_middle(pred, lead, joiner, behind):
    join_middle_into(pred, lead, joiner, behind)


@kernel
def _leave(pred, lead, leaver):
    leave_into(pred, lead, leaver)


@kernel
def _split(pred, lead, at):
    split_into(pred, lead, at)


@kernel
def _merge(pred, lead, rear, leader):
    merge_into(pred, lead, rear, leader)


def _copied(operation, pred, lead, *vehicles) -> tuple[np.ndarray, np.ndarray]:
    pred, lead = np.array(pred, np.int64), np.array(lead, np.int64)
    operation(pred, lead, *(int(v) for v in vehicles))
    return pred, lead


def join_back(pred, lead, joiner: int, leader: int) -> tuple[np.ndarray, np.ndarray]:
    return _copied(_join_back, pred, lead, joiner, leader)


def join_middle(pred, lead, joiner: int, behind: int) -> tuple[np.ndarray, np.ndarray]:
    return _copied(_join_middle, pred, lead, joiner, behind)


def leave(pred, lead, leaver: int) -> tuple[np.ndarray, np.ndarray]:
    return _copied(_leave, pred, lead, leaver)


def split(pred, lead, at: int) -> tuple[np.ndarray, np.ndarray]:
    return _copied(_split, pred, lead, at)


def merge(pred, lead, rear: int, leader: int) -> tuple[np.ndarray, np.ndarray]:
    return _copied(_merge, pred, lead, rear, leader)
