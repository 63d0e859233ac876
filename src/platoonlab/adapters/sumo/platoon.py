"""The platoon as SUMO sees it: one CC vehicle type per vehicle, vehicles on a route."""

from __future__ import annotations

from pathlib import Path

from ...core.model import Model

SPEED_CAP = 100.0  # [m/s] vType maxSpeed: a cap that never binds here


def text(x: float) -> str:
    """Full-precision text for SUMO (its parameters are parsed from strings)."""
    return repr(float(x))


def vehicle_ids(n: int) -> list[str]:
    return [f"v{i}" for i in range(n)]


def write_routes(model: Model, path: Path, edges: list[str], offset: float,
                 type_attributes: list[dict[str, float]] | None = None) -> Path:
    """Routes file: vehicle i of type t<i> (its lag as tauEngine, u_max / -u_min as
    accel / decel, minGap 0 so that SUMO's gap is platoonlab's bumper gap) departing at
    t = 0 at lane position ``offset + r_i(0)`` on the route's first edge."""
    veh = model.vehicles
    ids = vehicle_ids(veh.n)
    types, vehicles = [], []
    for i in range(veh.n):
        extra = "".join(f' {k}="{text(v)}"' for k, v in (type_attributes[i] if type_attributes else {}).items())
        types.append(f'  <vType id="t{i}" carFollowModel="CC" lanesCount="1" tauEngine="{text(veh.lag[i])}" '
                     f'accel="{text(veh.u_max[i])}" decel="{text(-veh.u_min[i])}" length="{text(veh.length[i])}" '
                     f'minGap="0" maxSpeed="{SPEED_CAP}" speedFactor="1" speedDev="0"{extra}/>')
        vehicles.append(f'  <vehicle id="{ids[i]}" type="t{i}" route="r" depart="0" '
                        f'departPos="{text(model.initial[0, i] + offset)}" departSpeed="{text(model.initial[1, i])}"/>')
    path.write_text("<routes>\n" + "\n".join(types) + f'\n  <route id="r" edges="{" ".join(edges)}"/>\n'
                    + "\n".join(vehicles) + "\n</routes>\n")
    return path
