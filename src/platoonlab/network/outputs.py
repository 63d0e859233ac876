"""metrics.json ``network`` of any radio channel (802.11p, C-V2X sidelink, 4G/5G Uu), for every kind
that beacons over one (docs/network.md, "Outputs"): the links' PDR and latency, the busy ratio and,
for the sidelink, each link's error types."""

from __future__ import annotations

import numpy as np


def network_metrics(stats, radio, receiver: np.ndarray, sender: np.ndarray) -> dict:
    """``stats``: the channel's counts summed over runs (radio/stats.RadioStats); ``radio``: its
    parameters; receiver, sender (E,): each link's ends."""
    network = stats.links(receiver, sender)
    kind = getattr(radio, "kind", "80211p")
    if kind == "cv2x":
        from .cv2x.stats import annotate

        annotate(network, radio, stats)
    elif kind != "80211p":  # 4G/5G Uu: the same entries
        network["channel"] = kind
    return network
