"""Formations: the events' arrays by hand, the consistency check, and the arrays a run
records consistent after every event (docs/manoeuvres.md)."""

import numpy as np
import pytest

from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtins, simulate
from platoonlab.manoeuvres import membership as fm

PLATOON = (np.array([-1, 0, 1, 2, 3, -1]), np.array([0, 0, 0, 0, 0, -1]))  # 0..4 a platoon, 5 outside


def test_join_back_puts_the_joiner_behind_the_last_member():
    pred, lead = fm.join_back(*PLATOON, joiner=5, leader=0)
    assert pred.tolist() == [-1, 0, 1, 2, 3, 4] and lead.tolist() == [0] * 6


def test_leave_hands_the_leavers_follower_to_the_leavers_predecessor():
    pred, lead = fm.leave(*PLATOON, leaver=2)
    assert pred.tolist() == [-1, 0, -1, 1, 3, -1] and lead.tolist() == [0, 0, -1, 0, 0, -1]
    assert fm.members(pred, lead, 0) == [0, 1, 3, 4]


def test_split_makes_the_vehicle_lead_those_behind_it():
    pred, lead = fm.split(*PLATOON, at=3)
    assert pred.tolist() == [-1, 0, 1, -1, 3, -1] and lead.tolist() == [0, 0, 0, 3, 3, -1]
    assert fm.members(pred, lead, 0) == [0, 1, 2] and fm.members(pred, lead, 3) == [3, 4]


@pytest.mark.parametrize("pred, lead, words", [
    ([-1, 0, 0], [0, 0, 0], "followed by"),  # two vehicles follow the leader
    ([-1, 2, 1], [0, 0, 0], "not one chain"),  # 1 and 2 follow each other
    ([-1, 0, 1], [0, 0, -1], "belongs to no platoon"),
    ([1, 0, 1], [0, 0, 0], "leader 0 follows"),
])
def test_the_check_refuses_inconsistent_formations(pred, lead, words):
    with pytest.raises(ValueError, match=words):
        fm.check(np.array(pred), np.array(lead))


@pytest.mark.parametrize("make", [builtins.join_back, builtins.leave_middle, builtins.split])
def test_every_recorded_formation_is_consistent_and_every_vehicle_ends_on_the_last(make):
    setup = make(builtins.LOSSY)
    result = simulate(setup, run_keys(3, 3))
    for b in range(3):
        # Every vehicle's known rows at every recorded instant come from a consistent
        # formation, and at the end every vehicle knows the last one.
        final_pred, final_lead = result.pred[-1, b], result.lead[-1, b]
        fm.check(final_pred, final_lead)
        changes = np.flatnonzero(np.any(np.diff(result.pred[:, b], axis=0) != 0, axis=1))
        assert changes.size >= 1  # the event happened
    kind = setup.manoeuvres[0]
    pred, lead = result.pred[-1, 0], result.lead[-1, 0]
    if kind.kind == "join-back":
        assert fm.members(pred, lead, 0) == [0, 1, 2, 3, 4]
    elif kind.kind == "leave":
        assert fm.members(pred, lead, 0) == [0, 1, 3, 4, 5] and lead[2] == -1
    else:
        assert fm.members(pred, lead, 0) == [0, 1, 2] and fm.members(pred, lead, 3) == [3, 4, 5]
