"""What the sidelink did, per link, for metrics.json ``network`` (docs/network.md, "C-V2X outputs").

The event level counts each lost beacon's error (half-duplex, below sensing, propagation,
collision, and beacons replaced before their subframe came: ``unsent``). The analytical level
decides delivery per beacon (uniform < PDR(d)) and splits the beacons it loses among the four
errors in the model's proportions at the link's mean distance (the per-beacon distances are not
kept): expected counts there; ``errors_basis`` says which."""

from __future__ import annotations

from .analytical import error_shares, tables
from .params import SidelinkMode4

ERROR_NAMES = {"hd": "half_duplex", "sen": "below_sensing", "pro": "propagation", "col": "collision"}
COUNTED = ("half_duplex", "below_sensing", "propagation", "collision", "unsent")  # platoon.ERRORS' order


def annotate(network: dict, radio: SidelinkMode4, stats=None) -> dict:
    """Turn the 802.11p-shaped ``network`` entry (radio/stats.RadioStats.links) into the sidelink's;
    ``stats``: the RadioStats, whose ``errors`` the event level fills."""
    network["channel"] = "cv2x"
    network["mode"] = radio.mode
    counted = stats is not None and stats.errors is not None
    if not counted:
        network["busy_ratio"] = float(tables(radio).errors.cbr)
    network["errors_basis"] = ("counted per beacon" if counted else "model shares at the link's mean distance")
    for e, link in enumerate(network["links"]):
        if link["pdr"] is None:
            link["errors"] = None
        elif counted:
            link["errors"] = {name: int(n) for name, n in zip(COUNTED, stats.errors[e])}
        else:
            lost = link["beacons"] * (1.0 - link["pdr"])
            shares = error_shares(radio, link["distance_mean"])
            link["errors"] = {ERROR_NAMES[k]: lost * v for k, v in shares.items()}
    return network
