"""What the sidelink did, per link, for metrics.json ``network`` (docs/network.md, "C-V2X outputs").

The analytical level decides delivery per beacon (uniform < PDR(d)); the beacons it loses are split
among the four error types in the model's proportions at the link's mean distance (the per-beacon
distances are not kept), so ``errors`` are expected counts there, ``errors_basis`` says so."""

from __future__ import annotations

from .analytical import error_shares, tables
from .params import SidelinkMode4

ERROR_NAMES = {"hd": "half_duplex", "sen": "below_sensing", "pro": "propagation", "col": "collision"}


def annotate(network: dict, radio: SidelinkMode4) -> dict:
    """Turn the 802.11p-shaped ``network`` entry (stats.RadioStats.links) into the sidelink's."""
    network["channel"] = "cv2x"
    network["mode"] = "lte-mode4"
    network["busy_ratio"] = float(tables(radio).errors.cbr)
    network["errors_basis"] = "model shares at the link's mean distance"
    for link in network["links"]:
        if link["pdr"] is None:
            link["errors"] = None
            continue
        lost = link["beacons"] * (1.0 - link["pdr"])
        shares = error_shares(radio, link["distance_mean"])
        link["errors"] = {ERROR_NAMES[k]: lost * v for k, v in shares.items()}
    return network
