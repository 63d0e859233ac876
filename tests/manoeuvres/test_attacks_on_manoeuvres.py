"""Forged manoeuvre messages (docs/manoeuvres.md, "Attacks on manoeuvres"): each is refused
by the protocol's check, and with the checks off the same attack does harm (so the check
is what stops it): a falsified join request from out of range, an ACCEPT replayed under
the leader's identity, a GAP_READY sent under the opener's identity before the gap is open."""

import dataclasses

import numpy as np
import pytest

from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate
from platoonlab.manoeuvres.setup import Defenses, ForgedMessages
from tests.manoeuvres.runs import phases, shortened


OFF = Defenses(checks=False)


def test_a_falsified_join_request_from_out_of_range_is_refused_and_the_honest_joiner_accepted():
    # (Its completion, ~31 s on, is the built-in's: its golden and benchmarks/manoeuvres.py.)
    setup = shortened(builtin("attack-fake-join-request"), 4.0)
    result = simulate(setup, run_keys(0, 2))
    assert np.all(result.rejected > 0) and np.all(result.first_rejected * setup.dt < 1.5)  # from t = 1 s
    for b in range(2):  # the leader answered the honest joiner: it approaches on the leader's ACCEPT
        assert phases(result, b, 4) == ["idle", "j-request", "j-approach"]
        assert phases(result, b, 0) == ["idle", "l-wait-position"]
    # The checks off: the leader takes the attacker's request and the honest one aborts at T_reply.
    undefended = simulate(dataclasses.replace(shortened(builtin("attack-fake-join-request"), 10.0), defenses=OFF),
                          run_keys(0, 1))
    assert undefended.rejected[0] == 0 and undefended.done[0, 0] == -1
    assert undefended.aborted[0, 0] == int(round(7.0 / setup.dt))
    assert "l-wait-position" in phases(undefended, 0, 0)


def test_a_replayed_accept_is_refused_by_its_nonce_and_the_leaders_reject_stands():
    setup = shortened(builtin("attack-replayed-accept"), 8.0)
    result = simulate(setup, run_keys(0, 2))
    assert np.all(result.rejected > 0) and np.all(result.done[:, 0] == -1) and np.all(result.aborted[:, 0] > 0)
    assert phases(result, 0, 4) == ["idle", "j-request", "idle"]  # refused: it never approached
    assert phases(result, 0, 0) == ["idle", "l-refusing", "idle"]
    assert np.all(result.y[:, :, 4] == 3.5)
    undefended = simulate(dataclasses.replace(setup, defenses=OFF), run_keys(0, 1))
    assert "j-approach" in phases(undefended, 0, 4)  # it acted on an answer the leader never gave


def _alongside(setup):
    """attack-fake-gap-ready with the joiner already in position beside vehicle 2 (10.5 m
    behind its rear, within PLEXE's JOIN_DISTANCE + 1 m): the gap starts to open at once."""
    pos = setup.position.copy()
    pos[8] = pos[2] - 4.0 - 10.5
    return dataclasses.replace(setup, position=pos)


def test_a_fake_gap_ready_is_refused_until_the_beacons_show_the_gap_open():
    setup = _alongside(builtin("attack-fake-gap-ready"))
    result = simulate(shortened(setup, 22.0), run_keys(0, 1))
    assert result.rejected[0] > 0 and result.collisions[0] == 0
    commit = np.flatnonzero(result.pred[:, 0, 3] == 8)[0]  # the opener follows the joiner: committed
    r = result.states[:, 0, :, 0]
    true_gap = r[commit, 2] - 4.0 - r[commit, 3]
    need = 2.0 * setup.laws.join_distance + 2.0 - setup.defenses.gap_tolerance
    assert true_gap >= need - 0.1  # beacons at most ~0.1 s old: within 0.1 m of the truth here
    undefended = simulate(dataclasses.replace(shortened(setup, 3.0), defenses=OFF), run_keys(0, 1))
    early = np.flatnonzero(undefended.pred[:, 0, 3] == 8)
    assert early.size and undefended.states[early[0], 0, 2, 0] - 4.0 - undefended.states[early[0], 0, 3, 0] < 10.0


def test_honest_manoeuvres_pass_every_check_and_raise_no_alarm():
    for name, duration in (("join-back-lossy", 4.0), ("leave-middle-lossy", 8.0)):
        result = simulate(shortened(builtin(name), duration), run_keys(0, 2))
        assert np.all(result.rejected == 0) and np.all(result.alarms == 0) and np.all(result.accused == 0)


@pytest.mark.parametrize("attack, words", [
    (ForgedMessages("fake-join-request", 9, 0, 1.0, 2.0), r"attacks\[0\]\.sender"),
    (ForgedMessages("fake-join-request", 5, 0, 2.0, 1.0), r"attacks\[0\]\.stop"),
    (ForgedMessages("jam", 5, 0, 1.0, 2.0), r"attacks\[0\]\.type"),
])
def test_bad_attacks_are_refused_naming_the_field(attack, words):
    with pytest.raises(InputError, match=words):
        simulate(dataclasses.replace(builtin("attack-fake-join-request"), attacks=(attack,)), run_keys(0, 1))
