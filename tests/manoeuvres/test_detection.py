"""The collaborative detector of forged manoeuvre messages (docs/manoeuvres.md, "Detecting
forged manoeuvre messages"): its residuals worked by hand; an alarm on a forger outside
the platoon isolates it (its later messages discarded before the supervisor); the
accusation travels in the beacons to a platoon that never heard the forger; a forgery
under the leader's or the opener's identity is flagged, never isolating the honest vehicle."""

import dataclasses
from collections import namedtuple

import numpy as np
import pytest

from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate
from platoonlab.manoeuvres.protocol import beacon_position
from platoonlab.manoeuvres.residuals import gap_residual, nonce_residual, request_residual
from platoonlab.manoeuvres.setup import Defenses, ForgedMessages
from tests.manoeuvres.runs import phases, shortened


Links = namedtuple("Links", "link length")
Copies = namedtuple("Copies", "sender")


def test_the_residuals_worked_by_hand():
    # Three vehicles; receiver 0's beacons of 1 and 2 (links 0 <- 1, 0 <- 2: copies 0, 1).
    d = Links(np.array([[-1, 0, 1], [2, -1, 3], [4, 5, -1]]), np.array([4.0, 4.0, 4.0]))
    view = Copies(np.array([[100.0, 25.0, 0.0, 0.0], [80.0, 24.0, 0.0, 0.0]] + [[0.0] * 4] * 5))
    fresh = np.array([990, 980, 0, 0, 0, 0])  # generated 10 and 20 steps before step 1000
    k, dt = 1000, 0.01
    front = beacon_position(d, view, fresh, k, dt, 0, 1)
    back = beacon_position(d, view, fresh, k, dt, 0, 2)
    assert front == pytest.approx(100.0 + 25.0 * 0.1) and back == pytest.approx(80.0 + 24.0 * 0.2)
    # eq. (6): a requester at 102.5 m seen from -250 m: 352.5 m, over the 300 m range.
    assert request_residual(front, -250.0) == pytest.approx(352.5)
    # eq. (7): GAP_READY claims the opened 22 m; the beacons show 102.5 - 4 - 84.8 = 13.7 m:
    # 8.3 m short, over the 0.5 m tolerance.
    assert gap_residual(front, 4.0, back, 22.0) == pytest.approx(22.0 - 13.7)
    assert gap_residual(front, 4.0, front - 4.0 - 22.2, 22.0) == pytest.approx(-0.2)  # an open gap: none short
    # eq. (8): the echo of the request's nonce, a replayed one (0: of no request of this run).
    assert nonce_residual(201, 201) == 0.0 and nonce_residual(0, 201) == 201.0


def test_an_alarm_on_a_forger_outside_the_platoon_isolates_it_and_discards_its_later_requests():
    setup = shortened(builtin("attack-fake-join-request"), 6.0)
    result = simulate(setup, run_keys(0, 2))
    # The first forged request (1.5 km out, over the range) is both refused and an alarm ...
    assert np.all(result.alarms == 1) and np.all(result.first_detected == result.first_rejected)
    # ... later ones (10 Hz until 30 s) never reach the check: the leader isolates vehicle 5.
    assert np.all(result.rejected == 1) and np.all(result.discarded > 20)
    assert np.all(result.isolated[:, 0, 5]) and result.false_alarms.sum() == 0
    assert np.all(result.isolated[:, 1:4, 5])  # its members adopted the accusation from its beacons
    assert not result.isolated[:, :, :5].any()  # nobody isolates an honest vehicle
    for b in range(2):  # the honest joiner is answered as before
        assert phases(result, b, 4) == ["idle", "j-request", "j-approach"]
    off = simulate(dataclasses.replace(setup, defenses=Defenses(checks=False)), run_keys(0, 1))
    assert off.alarms[0] == 0 and off.discarded[0] == 0 and off.accused[0].sum() == 0  # the detector is off too


def test_an_accusation_reaches_a_platoon_that_never_heard_the_forger():
    setup = shortened(builtin("attack-request-after-split"), 20.0)
    result = simulate(setup, run_keys(0, 2))
    # Only the old leader raised an alarm (the forger's requests before the split were
    # addressed to it); vehicle 3, leading since the split, isolates the forger all the same
    # and discards the requests it now gets from within range.
    assert np.all(result.alarms == 1) and np.all(result.done[:, 0] > 0)
    assert np.all(result.isolated[:, 3:6, 6]) and np.all(result.discarded > 20)
    for b in range(2):
        assert "l-wait-position" not in phases(result, b, 3)
    # Without the old leader's accusation (only the requests to vehicle 3), the range check
    # alone lets the forger in: vehicle 3 accepts it and waits for a joiner that never comes.
    alone = dataclasses.replace(setup, attacks=setup.attacks[1:])
    unwarned = simulate(alone, run_keys(0, 1))
    assert unwarned.alarms[0] == 0 and not unwarned.isolated[0, 3, 6]
    assert "l-wait-position" in phases(unwarned, 0, 3)


def test_a_replayed_accept_under_the_leaders_identity_is_flagged_not_isolating_the_leader():
    setup = shortened(builtin("attack-replayed-accept"), 8.0)
    result = simulate(setup, run_keys(0, 2))
    assert np.all(result.alarms > 0) and np.all(result.alarms == result.rejected)
    assert not result.isolated.any() and result.discarded.sum() == 0
    # The joiner still hears its leader: it takes the REJECT and ends (not on its timeout).
    assert phases(result, 0, 4) == ["idle", "j-request", "idle"]
    assert np.all(result.aborted[:, 0] < int(round(7.0 / setup.dt)))


def test_a_fake_gap_ready_under_the_openers_identity_is_flagged_and_the_join_completes():
    setup = builtin("attack-fake-gap-ready")
    result = simulate(setup, run_keys(0, 1))
    # Flagged from its first copy (the gap between 2 and 3 is 5 m, not 22 m), long before
    # the leader asks for the gap; neither the opener nor anyone else is isolated.
    assert result.first_detected[0] * setup.dt < 1.2 and result.alarms[0] > result.rejected[0] > 0
    assert not result.isolated.any() and result.false_alarms[0] == 0
    assert result.done[0, 0] > 0 and result.collisions[0] == 0


def _with_vehicle(setup, position, lane):
    """``setup`` with one more vehicle outside any platoon, at the leader's speed."""
    def more(a, x):
        return np.append(a, x)

    return dataclasses.replace(
        setup, position=more(setup.position, position), speed=more(setup.speed, setup.speed[0]),
        lane=more(setup.lane, lane), pred0=more(setup.pred0, -1), lead0=more(setup.lead0, -1),
        cruise=more(setup.cruise, setup.speed[0]), length=more(setup.length, setup.length[0]),
        lag=more(setup.lag, setup.lag[0]), u_min=more(setup.u_min, setup.u_min[0]),
        u_max=more(setup.u_max, setup.u_max[0]))


def test_a_merged_platoon_adopts_the_front_leaders_accusation_at_the_commit():
    # merge-lossy with a forger 1.5 km behind (vehicle 8) asking the front leader to let it
    # join before the rear leader's request: only the front leader hears it and accuses it.
    setup = _with_vehicle(builtin("merge-lossy"), -1500.0, 1)
    setup = dataclasses.replace(setup, attacks=(ForgedMessages("fake-join-request", 8, 0, 0.5, 1.5),))
    before = simulate(shortened(setup, 10.0), run_keys(0, 2))  # the rear platoon still apart
    assert np.all(before.isolated[:, :4, 8]) and not before.isolated[:, 4:, 8].any()
    merged = simulate(shortened(setup, 40.0), run_keys(0, 2))
    assert np.all(merged.done[:, 0] > 0) and np.all(merged.alarms == 1)
    assert np.all(merged.isolated[:, :8, 8])  # the rear leader 4 and its members too, after the commit


UNCOMPILED = """
import sys
import numpy as np
from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, simulate
from tests.manoeuvres.runs import shortened
r = simulate(shortened(builtin("attack-request-after-split"), 14.0), run_keys(3, 1), threads=1)
np.savez(sys.argv[1], **{f: getattr(r, f) for f in sys.argv[2:]})
"""


def test_the_detector_uncompiled_gives_the_same_bytes(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    fields = ("states", "phase", "rejected", "alarms", "false_alarms", "first_detected", "discarded", "accused")
    out = tmp_path / "uncompiled.npz"
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, "-c", UNCOMPILED, str(out), *fields], capture_output=True, text=True,
                          cwd=root, env={**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": str(root)})
    assert done.returncode == 0, done.stderr[-2000:]
    compiled = simulate(shortened(builtin("attack-request-after-split"), 14.0), run_keys(3, 1), threads=1)
    assert compiled.discarded[0] > 0 and compiled.isolated[0, 3, 6]  # the run exercises the detector
    uncompiled = np.load(out)
    for f in fields:
        assert getattr(compiled, f).tobytes() == uncompiled[f].tobytes(), f
