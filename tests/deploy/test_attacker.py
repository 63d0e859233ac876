"""The scenario's falsification made on real sockets by an attacker process of its own
(deploy/attacker.py): without authentication the forged beacons are taken and the platoon
moves away from its attack-free twin; with --auth every forgery is rejected and the run is
its twin again."""

from __future__ import annotations

import json

import pytest

from platoonlab.core.errors import InputError
from platoonlab.deploy.launcher import DeployOptions, deploy

# 4 vehicles, 3 s; vehicle 1's position claimed 5 m ahead from t = 0.5 s, to its follower 2.
# A 20 ms emulated latency: the genuine beacon and its forgery (t_gen + 1 ns) are delivered
# in that order at the same step, whatever the processes' order on the cores. (Without it
# the forgery races the genuine beacon: a receiver that read before the forgery came uses
# the genuine one, then the next genuine one; under load that is most steps.)
ATTACK = 'attacks=[{ type = "falsification", targets = [1], field = "position", offset = 5.0, start = 0.5 }]'
OVERRIDES = ["platoon.followers=3", "leader.t_start=0.3", "leader.v_cruise=22.0", "leader.accel=2.0", ATTACK,
             'network.latency={ type = "constant", value = 0.02 }']


def _deployed(tmp_path, auth: bool) -> dict:
    out = tmp_path / ("signed" if auth else "unsigned")
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=3.0, auth=auth), overrides=OVERRIDES, report=False)
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def unsigned(tmp_path_factory) -> dict:
    return _deployed(tmp_path_factory.mktemp("attack"), auth=False)


@pytest.fixture(scope="module")
def signed(tmp_path_factory) -> dict:
    return _deployed(tmp_path_factory.mktemp("attack"), auth=True)


def test_the_attacker_forges_every_beacon_of_its_target_in_the_window(unsigned):
    att = unsigned["realtime"]["attacker"]
    assert att["ran"] and att["attacks"] == ["falsification"]
    # Vehicle 1 beacons at 100 Hz; from t = 0.5 s to the end (3 s) ~250 of them, each forged
    # for its one listener (vehicle 2, L-P-F). The attacker hears every vehicle.
    assert 200 <= att["forged"] <= 255
    assert set(att["receivers"]) == {"2"}
    assert att["heard"] >= 3 * att["forged"]


def test_unsigned_forgeries_are_taken_and_move_the_platoon_away_from_its_twin(unsigned):
    att = unsigned["realtime"]["attacker"]
    assert att["forged_accepted"] >= att["forged"] - 5  # the last ones may come after the run's end
    assert att["rejected_datagrams"] == 0
    # The twin simulates the same information without the lie: vehicle 2 believed its
    # predecessor 5 m further ahead and closed on it.
    assert unsigned["twin"]["max_gap_difference"] > 0.5


def test_the_page_says_what_the_attacker_did(unsigned):
    from platoonlab.report.realtime import realtime_section

    att = unsigned["realtime"]["attacker"]
    html = realtime_section(unsigned["realtime"])
    assert (f"falsification: {att['forged']} forged beacons sent, {att['forged_accepted']} taken by their receivers"
            in html)
    assert "beacons signed (--auth)" in html


def test_signed_beacons_reject_every_forgery_and_the_run_is_its_twin(signed):
    att = signed["realtime"]["attacker"]
    assert signed["realtime"]["authenticated"]
    assert att["forged"] >= 200 and att["forged_accepted"] == 0
    assert att["rejected_datagrams"] >= att["forged"] - 5
    assert signed["twin"]["rms_gap_difference"] <= 0.01


def test_an_attack_the_attacker_cannot_make_is_refused_naming_the_field(tmp_path):
    spoofing = 'attacks=[{ type = "spoofing", targets = [1], offset = 3.5 }]'
    with pytest.raises(InputError, match="cannot make Spoofing") as err:
        deploy("deploy-lpf-loopback", tmp_path / "x", DeployOptions(duration=1.0),
               overrides=["platoon.followers=3", spoofing], report=False)
    assert err.value.field == "attacks"
    assert not (tmp_path / "x").exists()


def test_a_replay_forgery_carries_the_state_recorded_lag_seconds_before():
    from collections import defaultdict

    from platoonlab.attacks.payload import Replay
    from platoonlab.attacks.schedule import Schedule
    from platoonlab.deploy import wire
    from platoonlab.deploy.attacker import Attacker

    attacker = Attacker.__new__(Attacker)  # its forging alone: no process, no socket
    attacker.recorded = defaultdict(lambda: ([], []))
    replay = Replay(targets=(2,), schedule=Schedule(start=1.0), lag=0.5)
    start = 10**18
    for k in range(300):  # vehicle 2's beacons at 100 Hz, position = step
        attacker.recorded[2][0].append(start + k * 10_000_000)
        attacker.recorded[2][1].append((float(k), 20.0, 0.0, 0.0))
    now = wire.Beacon(2, 150, start + 150 * 10_000_000, (150.0, 20.0, 0.0, 0.0), 0.0)
    assert attacker._forgery(replay, now, 1.5) == (100.0, 20.0, 0.0, 0.0)  # 0.5 s = 50 steps before
    assert attacker._forgery(replay, now, 0.9) is None  # before the attack's start
    other = wire.Beacon(3, 150, now.t_gen_ns, now.state, 0.0)
    assert attacker._forgery(replay, other, 1.5) is None  # not a target


def test_over_multicast_the_attacker_joins_the_group_and_signed_beacons_still_hold(tmp_path):
    """Every vehicle and the attacker members of one group on loopback: the same forgeries,
    and --auth rejects them all."""
    from platoonlab.deploy.launcher import free_loopback_ports

    (_, port), = free_loopback_ports(1)
    peers = tmp_path / "peers.toml"
    peers.write_text(f'multicast = "239.255.42.9:{port}"\ninterface = "127.0.0.1"\n')
    out = tmp_path / "run"
    overrides = ["platoon.followers=2", "leader.t_start=0.2", "leader.accel=2.0", ATTACK]
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=1.5, peers=peers, auth=True), overrides=overrides,
           report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    links = metrics["realtime"]["links"]
    assert set(links) == {"1<-0", "2<-0", "2<-1"} and all(link["loss"] == 0.0 for link in links.values())
    att = metrics["realtime"]["attacker"]
    assert att["forged"] >= 90 and att["forged_accepted"] == 0 and att["rejected_datagrams"] >= att["forged"] - 5
    manifest = json.loads((out / "manifest.json").read_text())["deploy"]
    assert manifest["multicast"] == {"group": f"239.255.42.9:{port}", "interface": "127.0.0.1"}
    assert manifest["broadcast"] is None


@pytest.mark.parametrize("text, field", [
    ('multicast = "10.0.0.1:47000"\n', "multicast"),
    ('multicast = "239.1.1.1:47000"\nbroadcast = "127.255.255.255:47000"\n', "multicast"),
    ('multicast = "239.1.1.1:47000"\ninterface = "lo"\n', "multicast"),
    ('attacker = "nowhere"\n[vehicles]\n0 = "127.0.0.1:1"\n1 = "127.0.0.1:2"\n', "attacker"),
])
def test_a_bad_peers_file_names_its_field(tmp_path, text, field):
    from platoonlab.deploy.launcher import read_peers

    path = tmp_path / "peers.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_peers(path, 2)
    assert err.value.field == field


def test_a_flood_is_read_up_to_the_limit_and_the_run_goes_on(tmp_path):
    """A DoS on vehicle 2 from 0.5 s: the attacker floods its socket; vehicle 2 reads at most
    READ_LIMIT datagrams a step, ignores the flood (no such sender), runs every step; the
    vehicle not flooded never reaches the limit."""
    from platoonlab.deploy.transport import READ_LIMIT

    dos = 'attacks=[{ type = "dos", targets = [2], delivery = 0.5, start = 0.5 }]'
    out = tmp_path / "run"
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=2.0, flood_rate=100_000.0),
           overrides=["platoon.followers=2", "leader.t_start=0.2", dos], report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    rt = metrics["realtime"]
    att = rt["attacker"]
    assert att["attacks"] == ["denialofservice"] and att["flood_rate"] == 100_000.0
    assert att["flooded"]["2"] > READ_LIMIT * 10  # measured: what the attacker managed to send
    assert att["receivers"]["2"]["read_limit_hits"] > 0
    assert rt["vehicles"]["1"]["read_limit_hits"] == 0
    assert rt["vehicles"]["2"]["ignored_beacons"] > READ_LIMIT * 10
    assert rt["completed_step"] == 200 and not rt["interrupted"]
    assert rt["running"]["collisions"] == 0
