"""The frame level: an event model of the shared medium (docs/network.md, "Frame level").
"""

from __future__ import annotations

from .params import Radio80211p
from .phy import airtime


def max_latency(radio: Radio80211p, period: float) -> float:
    """The longest a beacon can take [s]: a beacon still queued when the sender's next one
    is generated is dropped (queue of one, as Veins' beacons), so it starts within one
    period and ends one airtime later (plus propagation, under a microsecond per 300 m)."""
    return period + airtime(radio.beacon_bytes + radio.mac_overhead_bytes) + 1e-5
