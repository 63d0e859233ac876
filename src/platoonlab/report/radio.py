"""PDR against distance, drawn from a run folder's files alone: each link's delivered
fraction at its mean distance (metrics.json ``network.links``) over the channel's PDR(d)
closed form (A-1)/(A-2), rebuilt from the resolved scenario.toml. The page draws it
(:func:`pdr_figure`); plots/pdr.png with ``--static`` or without Plotly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

CAPTION = ("Beacon delivery ratio of each link against its mean sender-receiver distance, over the "
           "channel's PDR(d): 802.11p's isolated link (no interference), or the C-V2X sidelink's model "
           "(Gonzalez-Martin et al. 2019, its four error types at the channel's density), or the 4G/5G Uu "
           "link's HARQ delivery (the same at every distance)")


def _pdr_data(run_dir: Path):
    """(network metrics, links' mean distances, their PDRs, the model's curve or None, its
    label, the title) of a run folder with a radio channel, else None."""
    try:
        network = json.loads((run_dir / "metrics.json").read_text()).get("network")
    except (OSError, ValueError):
        return None
    if not network or not network.get("links"):
        return None
    links = [x for x in network["links"] if x["pdr"] is not None]
    d = np.array([x["distance_mean"] for x in links])
    pdr = np.array([x["pdr"] for x in links])
    curve = _model_curve(run_dir, max(float(d.max(initial=1.0)) * 1.5, 100.0))
    label = "PDR(d), isolated link" if network.get("channel", "80211p") == "80211p" else "PDR(d), model"
    busy = network.get("busy_ratio")
    name = {"cv2x": "LTE-V2X Mode 4 beacons", "cellular-uu": "4G/5G Uu beacons"}.get(network.get("channel"),
                                                                                 "802.11p beacons")
    if network.get("mode") == "nr-mode2":
        name = "NR-V2X Mode 2 beacons"
    return network, d, pdr, curve, label, name + ("" if busy is None else f", channel busy ratio {busy:.3f}")


def pdr_figure(run_dir: Path) -> dict | None:
    """PDR against distance as a Plotly specification the page draws (the PNG's numbers)."""
    from . import interactive as ix

    found = _pdr_data(Path(run_dir))
    if found is None:
        return None
    network, d, pdr, curve, label, title = found
    data = []
    if curve is not None:
        data.append({"type": "scatter", "mode": "lines", "name": label, "x": ix.numbers(curve[0]),
                     "y": ix.numbers(curve[1]), "line": {"color": "#666", "width": 1.5},
                     "hovertemplate": "d = %{x:.4g} m<br>PDR %{y:.4g}<extra></extra>"})
    data.append({"type": "scatter", "mode": "markers", "name": f"links ({network.get('level')} level)",
                 "x": ix.numbers(d), "y": ix.numbers(pdr), "marker": {"size": 7, "color": ix.TAB10[0]},
                 "hovertemplate": "mean distance %{x:.4g} m<br>PDR %{y:.4g}<extra></extra>"})
    lay = ix.layout(title, "mean distance [m]", "packet delivery ratio [-]")
    lay["yaxis"]["range"] = [-0.02, 1.02]
    return ix.spec("pdr", CAPTION, data, lay, png="plots/pdr.png")


def write_pdr_plot(run_dir: Path) -> Path | None:
    run_dir = Path(run_dir)
    found = _pdr_data(run_dir)
    if found is None:
        (run_dir / "plots" / "pdr.png").unlink(missing_ok=True)
        return None
    from .style import new_figure, save_figure

    network, d, pdr, curve, label, title = found
    fig, (ax,) = new_figure()
    if curve is not None:
        ax.plot(*curve, color="0.4", linewidth=1.2, label=label)
    ax.plot(d, pdr, "o", markersize=4, label=f"links ({network.get('level')} level)")
    ax.set_xlabel("mean distance [m]")
    ax.set_ylabel("packet delivery ratio [-]")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.legend(loc="lower left")
    return save_figure(fig, run_dir / "plots" / "pdr.png")


def _model_curve(run_dir: Path, reach: float):
    from ..core.errors import InputError
    from ..scenario.build import radio_params
    from ..scenario.load import load
    from ..network.radio.analytical import pdr_exact

    try:
        network = load(run_dir / "scenario.toml").scenario.network
        channel = network.channel
    except (InputError, OSError, AttributeError):
        return None
    if channel is None:
        return None
    d = np.linspace(1.0, reach, 400)
    if channel.type == "cellular-uu":  # (U-2): the same at every distance
        from ..network.cellular.latency import law

        from ..scenario.build import cellular_params

        return d, np.full(d.shape, law(cellular_params(channel.model_copy(update={"trace": None}), None)).pdr)
    if channel.type == "cv2x":
        from ..network.cv2x.analytical import errors

        return d, errors(radio_params(channel, network.period), d).pdr
    return d, pdr_exact(radio_params(channel), d)
