"""The beacon's wire format, version 1 (docs/deploy.md, "Wire format").

One UDP datagram per beacon, little-endian, fixed header then an optional tag:

    offset size  field
         0    4  magic      b"PLTB"
         4    1  version    1
         5    1  flags      bit 0: the tag is an HMAC-SHA256 of bytes [0, 61) (truncated)
         6    2  sender     vehicle index (uint16)
         8    4  sequence   the sender's control step k of generation (uint32)
        12    8  t_gen      generation time, CLOCK_REALTIME [ns] (int64)
        20   32  state      position [m], speed [m/s], acceleration [m/s^2] at t_gen and the
                            command applied over the step before it [m/s^2] (float64 x 4):
                            the fields of core.history, what the engine's beacon of step k carries
        52    8  command    the command declared for the step that starts at t_gen [m/s^2]
        60    1  tag_len    bytes of tag that follow (0..32)
        61    n  tag

The sequence is the generation step: a receiver keeps a link's freshest beacon (largest
sequence), so a duplicated or reordered datagram changes nothing, as in the engine.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from dataclasses import dataclass

MAGIC = b"PLTB"
VERSION = 1
FLAG_HMAC = 0x01
MAX_TAG = 32
_HEADER = struct.Struct("<4sBBHIq4ddB")
HEADER_SIZE = _HEADER.size  # 61


class WireError(ValueError):
    """A datagram that is not a beacon of this version (counted by the receiver, never used)."""


@dataclass(frozen=True)
class Beacon:
    sender: int
    sequence: int  # generation step k
    t_gen_ns: int  # CLOCK_REALTIME [ns]
    state: tuple[float, float, float, float]  # r, v, a, u_{k-1}
    command: float  # u_k declared [m/s^2]
    tag: bytes = b""


def encode(beacon: Beacon, key: bytes | None = None, tag_len: int = 16) -> bytes:
    """The datagram of ``beacon``; with ``key`` its tag is HMAC-SHA256(key, header)[:tag_len]."""
    if key is None:
        tag, flags = beacon.tag, 0
    else:
        if not 1 <= tag_len <= MAX_TAG:
            raise ValueError(f"tag_len must be 1..{MAX_TAG}, got {tag_len}")
        tag, flags = b"\0" * tag_len, FLAG_HMAC
    if len(tag) > MAX_TAG:
        raise ValueError(f"a tag has at most {MAX_TAG} bytes, got {len(tag)}")
    header = _HEADER.pack(MAGIC, VERSION, flags, beacon.sender, beacon.sequence, beacon.t_gen_ns, *beacon.state,
                          beacon.command, len(tag))
    if key is not None:
        tag = hmac.new(key, header, hashlib.sha256).digest()[:tag_len]
    return header + tag


def decode(datagram: bytes, key: bytes | None = None) -> Beacon:
    """The beacon in ``datagram``; WireError for a wrong magic, version, length or tag."""
    if len(datagram) < HEADER_SIZE:
        raise WireError(f"datagram of {len(datagram)} bytes, a beacon has at least {HEADER_SIZE}")
    magic, version, flags, sender, seq, t_gen, r, v, a, u, command, tag_len = _HEADER.unpack_from(datagram)
    if magic != MAGIC:
        raise WireError(f"bad magic {magic!r}")
    if version != VERSION:
        raise WireError(f"unsupported version {version} (this is version {VERSION})")
    if tag_len > MAX_TAG or len(datagram) != HEADER_SIZE + tag_len:
        raise WireError(f"length {len(datagram)} does not match the header ({HEADER_SIZE} + tag {tag_len})")
    tag = bytes(datagram[HEADER_SIZE:])
    if key is not None:
        if not flags & FLAG_HMAC:
            raise WireError("unauthenticated beacon where a tag is required")
        want = hmac.new(key, bytes(datagram[:HEADER_SIZE]), hashlib.sha256).digest()[:tag_len]
        if not hmac.compare_digest(want, tag):
            raise WireError("authentication tag does not match")
    return Beacon(sender, seq, t_gen, (r, v, a, u), command, tag)
