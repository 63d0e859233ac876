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
    (lambda d: d[:4] + bytes([2]) + d[5:], "version"),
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
