"""Merge of two platoons (PLEXE MergeAtBack's flow) and the whole-platoon lane change
(docs/manoeuvres.md): their message flows, the formation they end on, the target lane's
check holding the platoon's leader until the time eq. (4) gives by hand, the abort path."""

import dataclasses

import numpy as np
import pytest

from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate
from platoonlab.manoeuvres import membership as fm
from platoonlab.manoeuvres.lanes import Road, target_lane_safe
from platoonlab.manoeuvres.setup import Manoeuvre, Timeouts
from tests.manoeuvres.runs import phases, shortened


def _stranger(setup, position, speed):
    """The platoon-lane-change set-up with its overtaking vehicle (vehicle 5) moved."""
    pos, v = setup.position.copy(), setup.speed.copy()
    pos[5], v[5] = position, speed
    return dataclasses.replace(setup, position=pos, speed=v, cruise=v.copy())


def test_merge_puts_the_rear_platoon_behind_the_front_one_in_order():
    pred = np.array([-1, 0, 1, -1, 3, 4, -1])
    lead = np.array([0, 0, 0, 3, 3, 3, -1])
    pred, lead = fm.merge(pred, lead, 3, 0)
    fm.check(pred, lead)
    assert fm.members(pred, lead, 0) == [0, 1, 2, 3, 4, 5] and lead[6] == -1 and pred[6] == -1


def test_merge_goes_through_plexes_merge_at_back_flow():
    result = simulate(shortened(builtin("merge"), 40.0), run_keys(0, 1))
    assert phases(result, 0, 4) == ["idle", "j-request", "j-approach", "j-in-position", "j-done", "idle"]
    assert phases(result, 0, 0) == ["idle", "l-wait-position", "l-wait-done", "idle"]
    assert result.done[0, 0] > 0 and result.aborted[0, 0] == -1
    # Before: two platoons; after: one, the rear members led by vehicle 0 (they followed
    # their own leader all along, so their predecessors never changed).
    assert result.lead[0, 0].tolist() == [0, 0, 0, 0, 4, 4, 4, 4]
    assert result.lead[-1, 0].tolist() == [0] * 8
    assert fm.members(result.pred[-1, 0], result.lead[-1, 0], 0) == list(range(8))
    assert result.collisions[0] == 0
    # The rear leader closed from its 49 m to PLEXE's in-position distance (s + 11 m) before
    # the commit, and is on its CACC at s = 5 m afterwards.
    r = result.states[..., 0]
    gap = r[:, 0, 3] - 4.0 - r[:, 0, 4]
    assert gap[0] == pytest.approx(49.0)
    commit = np.flatnonzero(result.pred[:, 0, 4] == 3)[0]
    assert gap[commit] < 16.0 + 0.5
    assert abs(gap[-1] - 5.0) < abs(gap[commit] - 5.0)


def test_under_total_loss_the_rear_platoon_stays_a_platoon_of_its_own():
    setup = dataclasses.replace(shortened(builtin("merge"), 12.0), loss=1.0)
    result = simulate(setup, run_keys(0, 1))
    assert result.done[0, 0] == -1 and result.aborted[0, 0] >= 0  # T_reply (5 s) after the request
    assert result.lead[-1, 0].tolist() == [0, 0, 0, 0, 4, 4, 4, 4]


def test_the_check_with_the_own_platoon_needs_only_s0():
    road = Road()
    position = np.array([[0.0, 9.0, 60.0]])  # ego, its predecessor 5 m ahead, a stranger 56 m ahead
    speed = np.full((1, 3), 25.0)
    y = np.array([[0.0, 3.5, 3.5]])
    length = np.full(3, 4.0)
    ego, lane = np.array([0]), np.array([1])
    assert not target_lane_safe(ego, lane, position, speed, y, length, road)[0]  # 5 m < 2 + 25 m
    own = np.array([[True, True, False]])
    assert target_lane_safe(ego, lane, position, speed, y, length, road, coop_with=own)[0]  # 5 m >= 2 m
    position[0, 2] = 30.0  # the stranger 26 m ahead: still 2 + 1 s x 25 m for it
    assert not target_lane_safe(ego, lane, position, speed, y, length, road, coop_with=own)[0]


def test_the_platoon_changes_lane_front_to_back_once_the_overtaker_is_far_enough_ahead():
    setup = builtin("platoon-lane-change")
    result = simulate(shortened(setup, 26.0), run_keys(0, 1))
    y = result.y[:, 0]
    t = result.time
    # Eq. (4) for the leader against the overtaker (front at -20 + 28 t, the leader's at
    # 25 t, 4 m long): gap -24 + 3 t >= 2 + 1 s x 25 m/s, first at t = 17 s (its closing
    # test holds throughout: it is faster). Before, the leader stays in its lane.
    assert np.all(y[t < 16.999, 0] == 0.0)
    starts = np.array([t[np.argmax(y[:, i] > 0.0)] for i in range(5)]) - setup.dt * setup.record_every
    assert starts[0] == pytest.approx(17.0, abs=0.011)
    # Mid-move (eq. 1 at s = 1/2) two seconds after the start, and in lane 1 after T = 4 s.
    assert y[np.searchsorted(t, 19.0 - 1e-9), 0] == pytest.approx(1.75, abs=1.64 * 0.011)
    assert np.all(np.diff(starts) > 0.0)  # each follower after its predecessor's order
    assert np.all(y[-1, :5] == 3.5) and y[-1, 5] == 3.5
    assert phases(result, 0, 0) == ["idle", "p-wait", "p-order", "l-wait-lanes", "idle"]
    assert phases(result, 0, 4) == ["idle", "p-last", "p-done", "idle"]
    assert result.done[0, 0] > 0 and result.collisions[0] == 0
    assert result.min_gap[0] >= 2.0


def test_with_the_target_lane_free_the_leader_moves_at_once():
    setup = _stranger(builtin("platoon-lane-change"), 200.0, 28.0)
    result = simulate(shortened(setup, 10.0), run_keys(0, 1))
    first = result.time[np.argmax(result.y[:, 0, 0] > 0.0)]
    assert first == pytest.approx(2.0 + setup.dt * setup.record_every, abs=1e-9)  # started at t = 2 s


def test_a_lane_that_stays_blocked_aborts_and_nobody_moves():
    # The stranger beside the leader at its speed: eq. (4) never holds; after T_position the
    # leader gives up (ABORT), nobody left the lane.
    setup = _stranger(builtin("platoon-lane-change"), 0.0, 25.0)
    setup = dataclasses.replace(shortened(setup, 12.0), timeouts=Timeouts(position=5.0))
    result = simulate(setup, run_keys(0, 1))
    assert result.done[0, 0] == -1 and result.aborted[0, 0] == int(round(7.0 / setup.dt))
    assert np.all(result.y[:, 0, :5] == 0.0) and result.collisions[0] == 0
    assert "aborting" in phases(result, 0, 0)


@pytest.mark.parametrize("change, words", [
    (dict(manoeuvres=(Manoeuvre("lane-change", 1.0, 0, leader=0, lane=0),)), r"manoeuvres\[0\]\.lane"),
    (dict(manoeuvres=(Manoeuvre("lane-change", 1.0, 0, leader=0, lane=2),)), r"manoeuvres\[0\]\.lane"),
    (dict(manoeuvres=(Manoeuvre("lane-change", 1.0, 2, leader=2, lane=1),)), r"manoeuvres\[0\]\.leader"),
    (dict(manoeuvres=(Manoeuvre("merge", 1.0, 5),)), r"manoeuvres\[0\]\.vehicle: vehicle 5 leads no platoon"),
])
def test_bad_merges_and_lane_changes_are_refused_naming_the_field(change, words):
    base = builtin("merge") if change["manoeuvres"][0].kind == "merge" else builtin("platoon-lane-change")
    with pytest.raises(InputError, match=words):
        simulate(dataclasses.replace(base, **change), run_keys(0, 1))


def test_a_merge_that_would_exceed_the_platoons_size_is_refused():
    # 4 + 4 vehicles against a limit of 7: the front leader answers REJECT, the rear stays apart.
    setup = dataclasses.replace(shortened(builtin("merge"), 6.0), max_members=7)
    result = simulate(setup, run_keys(0, 1))
    assert phases(result, 0, 0) == ["idle", "l-refusing", "idle"]
    assert phases(result, 0, 4) == ["idle", "j-request", "idle"] and result.aborted[0, 0] > 0
    assert result.lead[-1, 0].tolist() == [0, 0, 0, 0, 4, 4, 4, 4]
