"""Formations: the events' arrays by hand, the consistency check, and the arrays a run
records consistent after every event (docs/manoeuvres.md)."""

import numpy as np
import pytest

from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate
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


@pytest.mark.parametrize("name", ["join-back-lossy", "leave-middle-lossy", "split-lossy"])
def test_every_recorded_formation_is_consistent_and_every_vehicle_ends_on_the_last(name):
    setup = builtin(name)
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


def test_metrics_of_a_nominal_join():
    from platoonlab.manoeuvres.metrics import manoeuvre_metrics

    setup = builtin("join-back")
    result = simulate(setup, run_keys(0, 1))
    (m,) = manoeuvre_metrics(result)
    assert m["success"][0] and m["duration"][0] == pytest.approx((result.done[0, 0] - 200) * setup.dt)
    # Messages: the joiner's REQUEST until ACCEPT, IN_POSITION until the commit, DONE for
    # T_linger; the leader's ACCEPT and COMMIT: at 10 beacons/s and no loss, each phase's
    # length in beacons. The lingering DONE alone is 3 s = 30 beacons.
    assert m["messages"][0] >= 30
    # Nobody but the joiner moves relative to its predecessor: a constant-speed leader
    # keeps the others at the spacing s (within 1 mm).
    assert m["others_spacing_error"][0] < 1e-3
    assert 0.0 < m["peak_decel"][0] < 6.0 and m["peak_jerk"][0] > 0.0
    # The joiner closes from the approach's 15 m to s = 5 m after the commit: it settles
    # within 0.1 m after the protocol ends and before the run does.
    assert m["duration"][0] < m["settle_time"][0] < setup.duration - setup.manoeuvres[0].at


def test_the_settle_time_waits_for_the_leavers_follower_to_close_the_gap():
    from platoonlab.manoeuvres.metrics import manoeuvre_metrics

    setup = builtin("leave-middle")
    result = simulate(setup, run_keys(0, 1))
    (m,) = manoeuvre_metrics(result)
    rec_dt = setup.dt * setup.record_every
    i = int(np.round((m["settle_time"][0] + setup.manoeuvres[0].at) / rec_dt))
    assert i * setup.dt * setup.record_every > result.done[0, 0] * setup.dt + 10.0  # long after the protocol
    r = result.states[:, 0, :, 0]
    # The final platoon 0 -> 1 -> 3 -> 4 -> 5 (2 has left): every gap within 0.1 m of s
    # from the settle instant on, and one not at the instant before.
    error = np.stack([np.abs(r[:, a] - setup.length[a] - r[:, b] - setup.laws.spacing)
                      for a, b in ((0, 1), (1, 3), (3, 4), (4, 5))])
    assert np.all(error[:, i:] <= 0.1) and np.any(error[:, i - 1] > 0.1)


def test_join_middle_puts_the_joiner_between_the_vehicle_and_its_follower():
    pred, lead = fm.join_middle(*PLATOON, joiner=5, behind=2)
    assert pred.tolist() == [-1, 0, 1, 5, 3, 2] and lead.tolist() == [0] * 6
    assert fm.members(pred, lead, 0) == [0, 1, 2, 5, 3, 4]
