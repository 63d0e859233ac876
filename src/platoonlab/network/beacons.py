"""Beaconing over lossy, delayed links: the receiver keeps the freshest delivered beacon.

Sender j broadcasts every ``period`` with phase ``phase_j`` (both whole steps): at those
steps each outgoing link's channel decides loss and delay. The receiver's information on
a link at step k comes from the freshest beacon delivered by then (an older beacon that
arrives late changes nothing).

Here: the configuration, the channel's groups of links (senders of one phase draw from
one set of named streams) and the longest delay. The decisions are drawn block by block
by engine/compiled/plan.BeaconPlan and delivered by network/beacon_kernels.py, in the
compiled tick and, over every run at each step, in engine/beacon_network.BeaconNetwork.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.rng import RunKey
from .channel import LinkChannel, LinkChannelParams
from .topology import Links


@dataclass(frozen=True)
class BeaconConfig:
    period_steps: int
    phase_steps: np.ndarray  # (N,) per-sender offset in steps, 0 <= phase < period
    channel: LinkChannelParams
    # An 802.11p channel (network/radio/) replaces ``channel``'s loss and latency when set.
    radio: object = None


def group_name(phase: int) -> str:
    """The prefix of a beacon group's random streams (``<name>/loss``, ``<name>/latency`` ...)."""
    return f"beacon/phase{int(phase)}"


def channel_groups(config: BeaconConfig, links: Links, keys: list[RunKey], dt: float) -> list[tuple[int, LinkChannel]]:
    """(phase, channel) per group of links whose senders beacon at the same phase; each
    group draws from its own named random streams (``beacon/phase<p>``)."""
    phase_of_link = config.phase_steps[links.sender] % config.period_steps
    return [(int(phase), LinkChannel(config.channel, np.flatnonzero(phase_of_link == phase), keys, dt,
                                     name=group_name(phase)))
            for phase in np.unique(phase_of_link)]


def max_delay_steps(config: BeaconConfig, dt: float, channel_attacks=None) -> int:
    """The longest delay [steps] a beacon can take: the latency's, plus every delay
    injection's (each rounded up to whole steps on its own, as they are applied)."""
    if config.radio is not None:
        from .radio.frame import max_latency as frame_latency
        from .radio.analytical import max_latency

        longest = (max_latency(config.radio) if config.radio.level in ("analytical", "event")
                   else frame_latency(config.radio, config.period_steps * dt))
        steps = int(np.ceil(longest / dt - 1e-9))
    else:
        steps = int(np.ceil(config.channel.max_latency / dt - 1e-9))
    return steps + (0 if channel_attacks is None else channel_attacks.extra_steps)
