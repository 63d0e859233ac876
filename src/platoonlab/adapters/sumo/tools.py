"""Locating SUMO's binaries and building the straight road every SUMO run here uses."""

from __future__ import annotations

import subprocess
from pathlib import Path

from ...core.errors import PlatoonlabError

ROAD_LENGTH = 100_000.0  # [m]: long enough for any test or benchmark here
ROAD_SPEED = 70.0  # [m/s]: a lane speed limit that never binds


class SumoUnavailable(PlatoonlabError):
    """SUMO (the [sumo] extra) is not installed."""


def sumo_home() -> Path:
    try:
        import sumo
    except ImportError:
        from ...core.extras import install_command

        raise SumoUnavailable(f"SUMO is not installed: {install_command('sumo')}") from None
    return Path(sumo.SUMO_HOME)


def sumo_versions() -> dict[str, str]:
    """The installed SUMO packages and their versions (for the manifest of a SUMO run)."""
    from importlib import metadata

    out = {}
    for name in ("eclipse-sumo", "libsumo", "sumo-data"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def binary(name: str) -> Path:
    path = sumo_home() / "bin" / name
    if not path.exists():
        raise SumoUnavailable(f"SUMO binary {name} not found under {path.parent}")
    return path


def straight_road(folder: Path, length: float = ROAD_LENGTH, speed: float = ROAD_SPEED, lanes: int = 1,
                  lane_width: float | None = None) -> Path:
    """A straight edge ``road`` of ``lanes`` lanes (of ``lane_width`` [m]; default SUMO's
    3.2 m) from x = 0 to x = length, built with netconvert."""
    folder.mkdir(parents=True, exist_ok=True)
    nodes, edges, net = folder / "road.nod.xml", folder / "road.edg.xml", folder / "road.net.xml"
    nodes.write_text(f'<nodes>\n  <node id="a" x="0" y="0"/>\n  <node id="b" x="{length:.1f}" y="0"/>\n</nodes>\n')
    width = "" if lane_width is None else f' width="{lane_width!r}"'
    edges.write_text(f'<edges>\n  <edge id="road" from="a" to="b" numLanes="{lanes}" speed="{speed:.1f}"{width}/>\n'
                     '</edges>\n')
    subprocess.run([str(binary("netconvert")), "-n", str(nodes), "-e", str(edges), "-o", str(net),
                    "--no-warnings", "--no-turnarounds"], check=True, capture_output=True)
    return net
