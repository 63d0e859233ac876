"""The supervisor's transitions: the nominal flows, the timeouts and the abort path under
total loss, a message carried by the beacon of its generation step."""

import dataclasses

import numpy as np
import pytest

from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate
from platoonlab.manoeuvres import messages as msg
from platoonlab.manoeuvres.setup import Manoeuvre, Timeouts
from tests.manoeuvres.runs import phases, shortened


def test_join_back_goes_through_plexes_flow():
    result = simulate(shortened(builtin("join-back"), 36.0), run_keys(0, 1))
    assert phases(result, 0, 4) == ["idle", "j-request", "j-approach", "j-in-position", "j-done", "idle"]
    assert phases(result, 0, 0) == ["idle", "l-wait-position", "l-wait-done", "idle"]
    assert result.done[0, 0] > 0 and result.aborted[0, 0] == -1
    assert result.lead[-1, 0, 4] == 0 and result.pred[-1, 0, 4] == 3
    assert result.y[-1, 0, 4] == 0.0  # moved to the platoon's lane


def test_leave_and_split_flows():
    leave = simulate(shortened(builtin("leave-middle"), 15.0), run_keys(0, 1))
    assert phases(leave, 0, 2) == ["idle", "x-request", "x-changing", "x-left", "idle"]
    assert phases(leave, 0, 0) == ["idle", "l-wait-left", "idle"]
    split = simulate(shortened(builtin("split"), 10.0), run_keys(0, 1))
    assert phases(split, 0, 0) == ["idle", "l-split", "idle"]
    assert phases(split, 0, 3) == ["idle", "s-done", "idle"]


def test_join_middle_follows_plexes_joindemo_with_messages():
    # The joiner alongside the gap, the vehicle behind opens it (following the joiner at
    # JOIN_DISTANCE, its followers led by it meanwhile), the joiner changes lane into it.
    setup = builtin("join-middle-lossy", ["simulation.duration=66"])
    result = simulate(setup, run_keys(4, 4))
    assert np.all(result.done[:, 0] > 0) and np.all(result.aborted[:, 0] == -1)
    assert result.collisions.sum() == 0 and result.min_gap.min() > 4.0
    assert phases(result, 0, 8) == ["idle", "j-request", "j-approach", "j-in-position", "j-merging", "j-done", "idle"]
    assert phases(result, 0, 0) == ["idle", "l-wait-position", "l-open-gap", "l-wait-done", "idle"]
    assert phases(result, 0, 3) == ["idle", "f-opening", "f-ready", "idle"]
    assert result.pred[-1, :, 8].tolist() == [2] * 4 and result.pred[-1, :, 3].tolist() == [8] * 4
    # The gap was open (> 2 JOIN_DISTANCE + 2 = 22 m) when vehicle 3 said so.
    r = result.states[:, 0, :, 0]
    ready = np.flatnonzero(result.phase[:, 0, 3] == 16)[0]  # protocol.F_READY
    assert r[ready, 2] - setup.length[2] - r[ready, 3] > 22.0
    assert np.all(result.y[-1, :, 8] == 0.0)


def test_under_total_loss_the_joiner_times_out_aborts_and_the_platoon_never_changes():
    setup = dataclasses.replace(shortened(builtin("join-back"), 12.0), loss=1.0)
    result = simulate(setup, run_keys(0, 2))
    reply = int(round(setup.timeouts.reply / setup.dt))
    start = int(round(setup.manoeuvres[0].at / setup.dt))
    assert result.aborted[:, 0].tolist() == [start + reply] * 2 and result.done[:, 0].tolist() == [-1, -1]
    assert phases(result, 0, 4) == ["idle", "j-request", "aborting", "idle"]
    assert phases(result, 0, 0) == ["idle"]  # the leader never heard it
    assert np.all(result.pred[:, :, 4] == -1) and np.all(result.lead[:, :, 4] == -1)
    assert np.all(result.y[:, :, 4] == 3.5)  # stayed in its lane
    assert result.collisions.sum() == 0


def test_under_total_loss_a_leaver_stays_a_member():
    setup = dataclasses.replace(shortened(builtin("leave-middle"), 14.0), loss=1.0)
    result = simulate(setup, run_keys(0, 1))
    assert phases(result, 0, 2) == ["idle", "x-request", "aborting", "idle"]
    assert np.all(result.pred[:, 0] == result.pred[0, 0]) and np.all(result.y[:, 0] == 0.0)


def test_the_leader_aborts_a_join_whose_joiner_is_never_in_position_and_the_joiner_hears_it():
    # A joiner that cannot accelerate (u_max 0) never reaches the platoon; the leader's
    # position timeout (5 s here) sends ABORT, which the joiner hears and stops on.
    base = shortened(builtin("join-back"), 16.0)
    u_max = base.u_max.copy()
    u_max[4] = 0.0
    setup = dataclasses.replace(base, u_max=u_max, timeouts=Timeouts(position=5.0))
    result = simulate(setup, run_keys(0, 1))
    assert phases(result, 0, 0) == ["idle", "l-wait-position", "aborting", "idle"]
    assert phases(result, 0, 4) == ["idle", "j-request", "j-approach", "idle"]
    assert result.aborted[0, 0] > 0 and result.done[0, 0] == -1
    assert result.lead[-1, 0, 4] == -1


def test_a_join_at_ten_percent_loss_completes_without_collision():
    setup = shortened(builtin("join-back-lossy"), 36.0)
    result = simulate(setup, run_keys(11, 10))
    assert np.all(result.done[:, 0] > 0) and np.all(result.aborted[:, 0] == -1)
    assert result.collisions.sum() == 0 and result.min_gap.min() > 0.0
    assert np.all(result.lead[-1, :, 4] == 0)


def test_a_late_beacon_carries_the_message_of_its_generation_step():
    ring = msg.empty_ring(depth=8, n_runs=1, n=2)[0]
    msg.write(ring, 3 % 8, 0, msg.REQUEST, 1, 0, 0, 0, 0)
    msg.write(ring, 5 % 8, 0, msg.ABORT, 1, 0, 0, 0, 0)
    sender, receiver = np.array([0, 1]), np.array([1, 0])
    box, nonce, got, heard = np.zeros((2, 2), np.int64), np.zeros((2, 2), np.int64), np.zeros(2, np.int64), \
        np.full(2, -1, np.int64)
    # At step 6 link 1 <- 0 delivers the beacon generated at step 3 (latency 3 steps).
    msg.receive(ring, 3 % 8, sender[0], receiver[0], box, nonce, got, heard, np.zeros((2, 2), np.int64))
    assert box[1, 0] == msg.REQUEST and box[0, 1] == msg.NONE and got.tolist() == [0, 1]
    assert heard.tolist() == [-1, 0]


@pytest.mark.parametrize("change, words", [
    (dict(manoeuvres=(Manoeuvre("u-turn", 1.0, 4),)), r"manoeuvres\[0\]\.type"),
    (dict(manoeuvres=(Manoeuvre("join-back", 1.0, 9),)), r"manoeuvres\[0\]\.vehicle: 9"),
    (dict(manoeuvres=(Manoeuvre("join-back", -1.0, 4),)), r"manoeuvres\[0\]\.at"),
    (dict(manoeuvres=(Manoeuvre("join-back", 1.0, 2),)), "already in a platoon"),
    (dict(manoeuvres=(Manoeuvre("leave", 1.0, 4),)), "not a follower"),
    (dict(manoeuvres=(Manoeuvre("join-back", 1.0, 4, leader=2),)), r"manoeuvres\[0\]\.leader"),
])
def test_bad_manoeuvres_are_refused_naming_the_field(change, words):
    with pytest.raises(InputError, match=words):
        simulate(dataclasses.replace(builtin("join-back"), **change), run_keys(0, 1))
