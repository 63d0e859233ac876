"""Per-sender keys (`deploy --sign`): each beacon is signed with its sender's own Ed25519 key
(deploy/keys.py, wire flag bit 1), so a stolen vehicle key signs in that vehicle's name only."""

from __future__ import annotations

import json

import pytest

from platoonlab.core.errors import InputError
from platoonlab.deploy import wire
from platoonlab.deploy.keys import SenderKeys, generate
from platoonlab.deploy.launcher import DeployOptions, deploy

BEACON = wire.Beacon(sender=1, sequence=42, t_gen_ns=1_767_225_600_000_000_001, state=(10.0, 20.0, 0.5, 0.25),
                     command=0.125)


@pytest.fixture(scope="module")
def keys():
    private, public = generate(3)
    return [SenderKeys(p, public) for p in private], public


def test_signed_round_trip_and_layout(keys):
    mine, _ = keys
    data = wire.encode(BEACON, mine[1])
    assert len(data) == wire.HEADER_SIZE + 64 and data[5] == wire.FLAG_SIGNED and data[60] == 64
    got = wire.decode(data, mine[2])  # any receiver holding the public keys checks it
    assert (got.sender, got.sequence, got.state, got.command) == (1, 42, BEACON.state, BEACON.command)
    v2 = wire.Beacon(1, 42, 5, BEACON.state, 0.0, trajectory=tuple(float(q) for q in range(18)), made=40)
    assert wire.decode(wire.encode(v2, mine[1]), mine[0], horizon=5).trajectory == v2.trajectory


def test_a_key_signs_in_its_own_name_only(keys):
    mine, public = keys
    forged = wire.Beacon(2, 42, 5, BEACON.state, 0.0)  # vehicle 1's key, vehicle 2's name
    with pytest.raises(wire.WireError, match="signature does not match sender 2"):
        wire.decode(wire.encode(forged, mine[1]), mine[0])
    with pytest.raises(wire.WireError, match="unsigned"):
        wire.decode(wire.encode(BEACON), mine[0])
    with pytest.raises(wire.WireError, match="unsigned"):
        wire.decode(wire.encode(BEACON, b"k" * 32), mine[0])  # an HMAC tag is no signature
    altered = bytearray(wire.encode(BEACON, mine[1]))
    altered[20] ^= 1  # the position's lowest byte
    with pytest.raises(wire.WireError, match="signature does not match"):
        wire.decode(bytes(altered), mine[0])
    outsider = SenderKeys(None, {k: v for k, v in public.items() if k != "1"})  # does not know vehicle 1
    with pytest.raises(wire.WireError, match="signature does not match"):
        wire.decode(wire.encode(BEACON, mine[1]), outsider)


def test_the_attacker_with_a_stolen_key_forges_that_vehicle_only(tmp_path):
    """4 vehicles, 3 s; the positions of vehicles 1 and 2 falsified +5 m from 0.5 s, the attacker
    holding vehicle 1's private key: its forgeries in 1's name reach vehicle 2 and are taken,
    those in 2's name are rejected by vehicle 3."""
    attack = 'attacks=[{ type = "falsification", targets = [1, 2], field = "position", offset = 5.0, start = 0.5 }]'
    overrides = ["platoon.followers=3", "leader.t_start=0.3", "leader.v_cruise=22.0", "leader.accel=2.0", attack]
    out = tmp_path / "run"
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=3.0, sign=True, stolen_key=1), overrides=overrides,
           report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    rt, receivers = metrics["realtime"], metrics["realtime"]["attacker"]["receivers"]
    assert rt["signed"] and rt["stolen_key"] == 1
    assert receivers["2"]["forged_received"] >= 200 and receivers["2"]["rejected_datagrams"] == 0
    assert receivers["3"]["forged_received"] == 0 and receivers["3"]["rejected_datagrams"] >= 200
    assert rt["vehicles"]["1"]["rejected_datagrams"] == 0  # every genuine signed beacon checked out


def test_sign_is_refused_with_auth_and_a_stolen_key_needs_it(tmp_path):
    for options, field in ((DeployOptions(sign=True, auth=True), "--sign"), (DeployOptions(stolen_key=1), "--stolen-key"),
                           (DeployOptions(sign=True, stolen_key=9), "--stolen-key")):
        with pytest.raises(InputError) as exc:
            deploy("deploy-lpf-loopback", tmp_path / "x", options, overrides=["platoon.followers=2"], report=False)
        assert exc.value.field == field and not (tmp_path / "x").exists()
