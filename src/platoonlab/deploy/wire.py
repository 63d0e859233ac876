"""The beacon's wire format, versions 1 and 2 (docs/deploy.md, "Wire format").

One UDP datagram per beacon, little-endian. Version 1, the beacon alone:

    offset size  field
         0    4  magic      b"PLTB"
         4    1  version    1
         5    1  flags      bit 0: the tag is an HMAC-SHA256 of every byte before it (truncated);
                            bit 1: the tag is the sender's Ed25519 signature of every byte
                            before it (64 bytes; per-sender keys, keys.py)
         6    2  sender     vehicle index (uint16)
         8    4  sequence   the sender's control step k of generation (uint32)
        12    8  t_gen      generation time, CLOCK_REALTIME [ns] (int64)
        20   32  state      position [m], speed [m/s], acceleration [m/s^2] at t_gen and the
                            command applied over the step before it [m/s^2] (float64 x 4):
                            the fields of core.history, what the engine's beacon of step k carries
        52    8  command    the command declared for the step that starts at t_gen [m/s^2]
        60    1  tag_len    bytes of tag that follow (0..32)
        61    n  tag

Version 2, the beacon and the sender's predicted trajectory (the DMPC's x*_i(.|k_r),
docs/dmpc.md): bytes 0..59 as version 1 (version byte 2), then

        60    4  made       the step k_r at which the trajectory was computed (int32; -1: the
                            assumption before the first optimization instant)
        64    2  horizon    N [periods T] (uint16); the trajectory has N + 1 samples
        66  24(N+1)         position [m] x N+1, speed [m/s] x N+1, acceleration [m/s^2] x N+1
                            (float64), sample p at k_r + p T
        66 + 24(N+1)  1     tag_len
        67 + 24(N+1)  n     tag

The sequence is the generation step: a receiver keeps a link's freshest beacon (largest
sequence), so a duplicated or reordered datagram changes nothing, as in the engine. A
receiver that knows the horizon rejects a trajectory of another length.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from dataclasses import dataclass

MAGIC = b"PLTB"
VERSION = 1  # the beacon
VERSION_TRAJECTORY = 2  # the beacon with a predicted trajectory
FLAG_HMAC = 0x01
FLAG_SIGNED = 0x02
MAX_TAG = 32  # an HMAC tag
SIGNATURE_TAG = 64  # an Ed25519 signature
MAX_HORIZON = 2000  # 48 kB of trajectory: a datagram stays below UDP's 65 507 bytes
_COMMON = struct.Struct("<4sBBHIq4dd")  # bytes 0..59 of both versions
_TRAJECTORY = struct.Struct("<iH")  # made, horizon
_HEADER = struct.Struct("<4sBBHIq4ddB")
HEADER_SIZE = _HEADER.size  # 61: version 1 without its tag
TRAJECTORY_HEADER_SIZE = _COMMON.size + _TRAJECTORY.size  # 66


class WireError(ValueError):
    """A datagram that is not a beacon of these versions (counted by the receiver, never used)."""


@dataclass(frozen=True)
class Beacon:
    sender: int
    sequence: int  # generation step k
    t_gen_ns: int  # CLOCK_REALTIME [ns]
    state: tuple[float, float, float, float]  # r, v, a, u_{k-1}
    command: float  # u_k declared [m/s^2]
    tag: bytes = b""
    trajectory: tuple[float, ...] | None = None  # version 2: 3 (N + 1) values, positions then speeds then accelerations
    made: int = -1  # version 2: the step the trajectory was computed at

    @property
    def horizon(self) -> int | None:
        return None if self.trajectory is None else len(self.trajectory) // 3 - 1


def datagram_size(horizon: int | None, tag_len: int = 0) -> int:
    """Bytes of a beacon (horizon None: version 1) with a tag of tag_len bytes."""
    return (HEADER_SIZE if horizon is None else TRAJECTORY_HEADER_SIZE + 24 * (horizon + 1) + 1) + tag_len


def _signs(key) -> bool:
    """key is a keys.SenderKeys (per-sender signatures), not an HMAC key (bytes)."""
    return key is not None and not isinstance(key, (bytes, bytearray))


def encode(beacon: Beacon, key=None, tag_len: int = 16) -> bytes:
    """The datagram of ``beacon`` (version 2 if it carries a trajectory); with ``key`` (bytes)
    its tag is HMAC-SHA256(key, every byte before the tag)[:tag_len]; with a keys.SenderKeys
    that can sign, the tag is its Ed25519 signature of every byte before it."""
    if _signs(key):
        tag, flags = b"\0" * SIGNATURE_TAG, FLAG_SIGNED
    elif key is None:
        tag, flags = beacon.tag, 0
    else:
        if not 1 <= tag_len <= MAX_TAG:
            raise ValueError(f"tag_len must be 1..{MAX_TAG}, got {tag_len}")
        tag, flags = b"\0" * tag_len, FLAG_HMAC
    if len(tag) > (SIGNATURE_TAG if flags & FLAG_SIGNED else MAX_TAG):
        raise ValueError(f"a tag has at most {MAX_TAG} bytes, got {len(tag)}")
    traj = beacon.trajectory
    version = VERSION if traj is None else VERSION_TRAJECTORY
    body = _COMMON.pack(MAGIC, version, flags, beacon.sender, beacon.sequence, beacon.t_gen_ns, *beacon.state,
                        beacon.command)
    if traj is not None:
        if len(traj) % 3 or not 1 <= len(traj) // 3 <= MAX_HORIZON + 1:
            raise ValueError(f"a trajectory has 3 (N + 1) values, N = 0..{MAX_HORIZON}; got {len(traj)}")
        body += _TRAJECTORY.pack(beacon.made, len(traj) // 3 - 1) + struct.pack(f"<{len(traj)}d", *traj)
    body += bytes([len(tag)])
    if _signs(key):
        tag = key.sign(body)
    elif key is not None:
        tag = hmac.new(key, body, hashlib.sha256).digest()[:tag_len]
    return body + tag


def decode(datagram: bytes, key=None, horizon: int | None = None) -> Beacon:
    """The beacon in ``datagram``; WireError for a wrong magic, version, length or tag, and,
    given ``horizon``, for a trajectory of another horizon. ``key``: the run's HMAC key
    (bytes), or a keys.SenderKeys (the tag must be the claimed sender's signature)."""
    if len(datagram) < HEADER_SIZE:
        raise WireError(f"datagram of {len(datagram)} bytes, a beacon has at least {HEADER_SIZE}")
    magic, version, flags, sender, seq, t_gen, r, v, a, u, command = _COMMON.unpack_from(datagram)
    if magic != MAGIC:
        raise WireError(f"bad magic {magic!r}")
    trajectory, made = None, -1
    if version == VERSION:
        body = HEADER_SIZE
    elif version == VERSION_TRAJECTORY:
        if len(datagram) < TRAJECTORY_HEADER_SIZE + 1:
            raise WireError(f"datagram of {len(datagram)} bytes, a version 2 beacon has at least "
                            f"{TRAJECTORY_HEADER_SIZE + 1}")
        made, n = _TRAJECTORY.unpack_from(datagram, _COMMON.size)
        if horizon is not None and n != horizon:
            raise WireError(f"a trajectory of horizon {n}, this receiver's is {horizon}")
        body = TRAJECTORY_HEADER_SIZE + 24 * (n + 1) + 1
        if len(datagram) < body:
            raise WireError(f"length {len(datagram)} does not hold a trajectory of horizon {n} ({body} + tag)")
        trajectory = struct.unpack_from(f"<{3 * (n + 1)}d", datagram, TRAJECTORY_HEADER_SIZE)
    else:
        raise WireError(f"unsupported version {version} (this is versions {VERSION} and {VERSION_TRAJECTORY})")
    tag_len = datagram[body - 1]
    if tag_len > (SIGNATURE_TAG if flags & FLAG_SIGNED else MAX_TAG) or len(datagram) != body + tag_len:
        raise WireError(f"length {len(datagram)} does not match the header ({body} + tag {tag_len})")
    tag = bytes(datagram[body:])
    if _signs(key):
        if not flags & FLAG_SIGNED:
            raise WireError("unsigned beacon where the sender's signature is required")
        if not key.verify(sender, bytes(datagram[:body]), tag):
            raise WireError(f"signature does not match sender {sender}'s key")
    elif key is not None:
        if not flags & FLAG_HMAC:
            raise WireError("unauthenticated beacon where a tag is required")
        want = hmac.new(key, bytes(datagram[:body]), hashlib.sha256).digest()[:tag_len]
        if not hmac.compare_digest(want, tag):
            raise WireError("authentication tag does not match")
    return Beacon(sender, seq, t_gen, (r, v, a, u), command, tag, trajectory, made)


# --------------------------------------------------------------------------- the junction's order
# The coordinator's virtual-platoon order (deploy/coordinator.py, docs/deploy.md "The junction"),
# one UDP datagram, little-endian:
#
#     offset size  field
#          0    4  magic      b"PLTO"
#          4    1  version    1
#          5    1  flags      bit 0: HMAC-SHA256 tag, as the beacon's
#          6    2  members    M (uint16)
#          8    4  order      the order's version q (uint32): one more at every join
#         12    4  sent_step  the coordinator's control step when it sent it (uint32)
#         16    4  leader_step k_0, the step the virtual leader starts at (int32)
#         20    8  t_gen      CLOCK_REALTIME [ns] when sent (int64)
#         28    8  leader_x   x_L(k_0) [m], the virtual leader's position at k_0 (float64); it
#                             moves at the crossing speed v*: x_L(k) = x_L(k_0) + v* (k - k_0) dt
#         36   12M per member: vehicle (uint16), rank (uint16), slot D [m] behind the leader (float64)
#    36 + 12M   1  tag_len
#    37 + 12M   n  tag
ORDER_MAGIC = b"PLTO"
ORDER_VERSION = 1
_ORDER = struct.Struct("<4sBBHIIiqd")
_MEMBER = struct.Struct("<HHd")
ORDER_HEADER_SIZE = _ORDER.size  # 36


@dataclass(frozen=True)
class Order:
    version: int  # q: the number of joins so far
    sent_step: int
    leader_step: int  # k_0
    t_gen_ns: int
    leader_x: float  # x_L(k_0) [m]
    members: tuple[tuple[int, int, float], ...]  # (vehicle, rank, D [m])


def is_order(datagram: bytes) -> bool:
    return bytes(datagram[:4]) == ORDER_MAGIC


def encode_order(order: Order, key: bytes | None = None, tag_len: int = 16) -> bytes:
    body = _ORDER.pack(ORDER_MAGIC, ORDER_VERSION, FLAG_HMAC if key is not None else 0, len(order.members),
                       order.version, order.sent_step, order.leader_step, order.t_gen_ns, order.leader_x)
    body += b"".join(_MEMBER.pack(v, r, d) for v, r, d in order.members)
    if key is None:
        return body + b"\0"
    body += bytes([tag_len])
    return body + hmac.new(key, body, hashlib.sha256).digest()[:tag_len]


def decode_order(datagram: bytes, key: bytes | None = None) -> Order:
    """The order in ``datagram``; WireError for a wrong magic, version, length or tag."""
    if len(datagram) < ORDER_HEADER_SIZE + 1:
        raise WireError(f"datagram of {len(datagram)} bytes, an order has at least {ORDER_HEADER_SIZE + 1}")
    magic, version, flags, m, q, sent, k0, t_gen, x0 = _ORDER.unpack_from(datagram)
    if magic != ORDER_MAGIC or version != ORDER_VERSION:
        raise WireError(f"not an order of version {ORDER_VERSION} (magic {magic!r}, version {version})")
    body = ORDER_HEADER_SIZE + _MEMBER.size * m + 1
    if len(datagram) < body or len(datagram) != body + datagram[body - 1]:
        raise WireError(f"length {len(datagram)} does not match an order of {m} members")
    tag = bytes(datagram[body:])
    if key is not None:
        if not flags & FLAG_HMAC:
            raise WireError("unauthenticated order where a tag is required")
        if not hmac.compare_digest(hmac.new(key, bytes(datagram[:body]), hashlib.sha256).digest()[:len(tag)], tag) \
                or not tag:
            raise WireError("authentication tag does not match")
    members = tuple(_MEMBER.unpack_from(datagram, ORDER_HEADER_SIZE + _MEMBER.size * p) for p in range(m))
    return Order(q, sent, k0, t_gen, x0, members)
