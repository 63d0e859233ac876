"""The platoon as SUMO sees it: one CC vehicle type per vehicle, vehicles on a route."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...core.model import Model

SPEED_CAP = 100.0  # [m/s] vType maxSpeed: a cap that never binds here


def text(x: float) -> str:
    """Full-precision text for SUMO (its parameters are parsed from strings)."""
    return repr(float(x))


def vehicle_ids(n: int) -> list[str]:
    return [f"v{i}" for i in range(n)]


def write_routes(model: Model, path: Path, edges: list[str], offset: float,
                 type_attributes: list[dict[str, float]] | None = None) -> Path:
    """Routes file of a platoon model: :func:`write_vehicles` with its vehicles and initial state."""
    veh = model.vehicles
    return write_vehicles(path, edges, offset, veh.lag, veh.u_min, veh.u_max, veh.length, model.initial[0],
                          model.initial[1], type_attributes)


def write_vehicles(path: Path, edges: list[str], offset: float, lag, u_min, u_max, length, position, speed,
                   type_attributes: list[dict[str, float]] | None = None, lane=None, lanes: int = 1) -> Path:
    """Routes file: vehicle i of type t<i> (its lag as tauEngine, u_max / -u_min as accel /
    decel, minGap 0 so that SUMO's gap is platoonlab's bumper gap) departing at t = 0 at
    lane position ``offset + position[i]`` on the route's first edge, in lane ``lane[i]``
    (SUMO's numbering, 0 the rightmost; default: SUMO's choice) of a road of ``lanes``."""
    ids = vehicle_ids(len(lag))
    types, vehicles = [], []
    for i in range(len(lag)):
        extra = "".join(f' {k}="{text(v)}"' for k, v in (type_attributes[i] if type_attributes else {}).items())
        types.append(f'  <vType id="t{i}" carFollowModel="CC" lanesCount="{lanes}" tauEngine="{text(lag[i])}" '
                     f'accel="{text(u_max[i])}" decel="{text(-u_min[i])}" length="{text(length[i])}" '
                     f'minGap="0" maxSpeed="{SPEED_CAP}" speedFactor="1" speedDev="0"{extra}/>')
        where = "" if lane is None else f' departLane="{int(np.asarray(lane)[i])}"'
        vehicles.append(f'  <vehicle id="{ids[i]}" type="t{i}" route="r" depart="0" '
                        f'departPos="{text(position[i] + offset)}" departSpeed="{text(speed[i])}"{where}/>')
    path.write_text("<routes>\n" + "\n".join(types) + f'\n  <route id="r" edges="{" ".join(edges)}"/>\n'
                    + "\n".join(vehicles) + "\n</routes>\n")
    return path
