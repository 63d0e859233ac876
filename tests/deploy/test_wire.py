"""The beacon wire format: what is encoded is decoded, and nothing else is accepted."""

import struct

import pytest

from platoonlab.deploy import wire

BEACON = wire.Beacon(sender=7, sequence=123456, t_gen_ns=1_767_225_600_123_456_789,
                     state=(1234.5678, 29.97, -0.125, 1.5e-3), command=-2.25)


def test_round_trip_keeps_every_field_bit_for_bit():
    data = wire.encode(BEACON)
    assert len(data) == wire.HEADER_SIZE == 61
    assert wire.decode(data) == BEACON


def test_layout_is_the_documented_one():
    data = wire.encode(BEACON)
    assert data[:4] == b"PLTB" and data[4] == 1
    assert struct.unpack_from("<H", data, 6)[0] == 7
    assert struct.unpack_from("<I", data, 8)[0] == 123456
    assert struct.unpack_from("<q", data, 12)[0] == BEACON.t_gen_ns
    assert struct.unpack_from("<4d", data, 20) == BEACON.state
    assert struct.unpack_from("<d", data, 52)[0] == -2.25
    assert data[60] == 0


def test_authenticated_round_trip_and_forgery():
    key = b"platoon-secret"
    data = wire.encode(BEACON, key=key, tag_len=16)
    assert len(data) == 61 + 16 and data[5] & wire.FLAG_HMAC
    assert wire.decode(data, key=key).state == BEACON.state
    forged = bytearray(data)
    forged[20] ^= 0x01  # one bit of the position
    with pytest.raises(wire.WireError, match="tag"):
        wire.decode(bytes(forged), key=key)
    with pytest.raises(wire.WireError, match="tag"):
        wire.decode(data, key=b"another key")
    with pytest.raises(wire.WireError, match="unauthenticated"):
        wire.decode(wire.encode(BEACON), key=key)


@pytest.mark.parametrize("corrupt, message", [
    (lambda d: b"XXXX" + d[4:], "magic"),
    (lambda d: d[:4] + bytes([3]) + d[5:], "version"),
    (lambda d: d[:-1], "at least"),
    (lambda d: d + b"\0", "length"),
    (lambda d: d[:60] + bytes([4]) + b"abc", "length"),  # tag_len says 4, 3 follow
    (lambda d: d[:60] + bytes([40]) + b"\0" * 40, "length"),  # longer than any tag
])
def test_decode_rejects(corrupt, message):
    with pytest.raises(wire.WireError, match=message):
        wire.decode(corrupt(wire.encode(BEACON)))


def test_encode_refuses_oversized_tags():
    with pytest.raises(ValueError):
        wire.encode(wire.Beacon(0, 0, 0, (0.0,) * 4, 0.0, tag=b"x" * 33))
    with pytest.raises(ValueError):
        wire.encode(BEACON, key=b"k", tag_len=0)


# Version 2: the beacon with a DMPC trajectory (horizon 5: 6 samples of p, v, a).
TRAJ = tuple(float(x) for x in [0.4 + 0.01 * p for p in range(6)] + [0.05 + 0.001 * p for p in range(6)]
             + [-0.125 * p for p in range(6)])
BEACON_V2 = wire.Beacon(sender=2, sequence=41, t_gen_ns=1_767_225_600_987_654_321, state=(0.4, 0.05, 0.0, 0.01),
                        command=0.02, trajectory=TRAJ, made=40)


def test_version2_round_trip_and_layout():
    data = wire.encode(BEACON_V2)
    assert len(data) == wire.datagram_size(5) == 66 + 24 * 6 + 1
    assert data[4] == 2 and data[:4] == b"PLTB"
    assert struct.unpack_from("<iH", data, 60) == (40, 5)
    assert struct.unpack_from("<6d", data, 66) == TRAJ[:6]  # positions first
    assert struct.unpack_from("<6d", data, 66 + 96) == TRAJ[12:]  # accelerations last
    assert data[66 + 144] == 0  # tag_len
    back = wire.decode(data, horizon=5)
    assert back == BEACON_V2 and back.horizon == 5
    assert wire.decode(wire.encode(BEACON)).trajectory is None  # version 1 still decodes


def test_version2_checks_horizon_length_and_tag():
    data = wire.encode(BEACON_V2)
    with pytest.raises(wire.WireError, match="horizon 5"):
        wire.decode(data, horizon=20)
    for bad in (data[:-2], data + b"\0", data[:64] + struct.pack("<H", 6) + data[66:]):
        with pytest.raises(wire.WireError, match="length|does not hold"):
            wire.decode(bad)
    key = b"k" * 32
    signed = wire.encode(BEACON_V2, key=key)
    assert wire.decode(signed, key=key, horizon=5).trajectory == TRAJ
    forged = bytearray(signed)
    forged[66 + 8] ^= 0x01  # one bit of the second predicted position
    with pytest.raises(wire.WireError, match="tag"):
        wire.decode(bytes(forged), key=key)
    with pytest.raises(ValueError):
        wire.encode(wire.Beacon(0, 0, 0, (0.0,) * 4, 0.0, trajectory=(0.0,) * 7))


ORDER = wire.Order(version=3, sent_step=271, leader_step=250, t_gen_ns=1_767_225_600_987_654_321,
                   leader_x=-149.99999999999886, members=((0, 0, 0.0), (2, 1, 15.95), (1, 2, 34.396680715673206)))


def test_order_round_trip_and_layout():
    data = wire.encode_order(ORDER)
    assert len(data) == wire.ORDER_HEADER_SIZE + 12 * 3 + 1 == 73
    assert wire.is_order(data) and not wire.is_order(wire.encode(BEACON))
    assert wire.decode_order(data) == ORDER
    assert data[:4] == b"PLTO" and data[4] == 1 and struct.unpack_from("<H", data, 6)[0] == 3
    assert struct.unpack_from("<IIiqd", data, 8) == (3, 271, 250, ORDER.t_gen_ns, ORDER.leader_x)
    assert struct.unpack_from("<HHd", data, 36 + 12) == (2, 1, 15.95)


def test_order_checks_length_and_tag():
    key = b"k" * 32
    signed = wire.encode_order(ORDER, key)
    assert wire.decode_order(signed, key) == ORDER
    with pytest.raises(wire.WireError, match="tag does not match"):
        wire.decode_order(signed, b"x" * 32)
    with pytest.raises(wire.WireError, match="unauthenticated"):
        wire.decode_order(wire.encode_order(ORDER), key)
    with pytest.raises(wire.WireError, match="does not match an order"):
        wire.decode_order(wire.encode_order(ORDER)[:-13])
    forged = bytearray(signed)
    forged[36 + 12 + 4] ^= 1  # another slot for vehicle 2
    with pytest.raises(wire.WireError, match="tag does not match"):
        wire.decode_order(bytes(forged), key)
