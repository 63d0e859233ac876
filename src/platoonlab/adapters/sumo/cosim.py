"""SUMO co-simulation: SUMO moves the vehicles, platoonlab does everything else.

platoonlab's beacons, channels, attacks and any controller compute each vehicle's
acceleration every step; SUMO applies it as a fixed CC acceleration (so its own command
path, engine lag and clamps move the vehicle) on a SUMO network: a generated straight
road by default, or a user's ``.net.xml`` and route. The plant records the command as
SUMO does (the same formula as platoonlab's ``plexe-euler``), so with that integrator a
co-simulated run equals the native one; SUMO writes its FCD output, and a ``.sumocfg``
opens the network and the platoon in sumo-gui.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core.model import Model
from ...vehicles.dynamics import PlexeEuler
from .platoon import text, vehicle_ids, write_routes
from .tools import straight_road

ROAD_OFFSET = 1000.0  # [m] lane position of the leader at t = 0 on the generated road

# Written next to run.sumocfg: the config alone would let SUMO drive the platoon with
# its own models; this replays the co-simulated motion from fcd.xml through TraCI.
# moveToXY alone moves a vehicle but leaves its speed to SUMO's car-following model, which
# then brakes against the imposed motion: ~4000 'emergency braking' warnings on a 20 s run.
# Each step's FCD speed is set as well (speed mode 0: no checks), and step k is placed
# before the simulation step that reaches t_k (a moveToXY takes effect in the next step;
# placed after it, every vehicle trailed by one step, 0.3 m at 30 m/s).
REPLAY = '''"""Replay this co-simulated run in sumo-gui: python replay.py  (needs eclipse-sumo and traci).

Set SUMO_BINARY=sumo to replay without a display, REPLAY_CHECK=1 to print how far the
replayed positions are from fcd.xml.
"""
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import sumo
import traci

here = Path(__file__).resolve().parent
binary = Path(sumo.SUMO_HOME) / "bin" / os.environ.get("SUMO_BINARY", "sumo-gui")
check = os.environ.get("REPLAY_CHECK") == "1"
steps = [[(v.get("id"), float(v.get("x")), float(v.get("y")), float(v.get("angle")), float(v.get("speed")))
          for v in ts.iter("vehicle")] for ts in ET.parse(here / "fcd.xml").getroot().iter("timestep")]
traci.start([str(binary), "-c", str(here / "run.sumocfg"), "--start", "--quit-on-end", "--no-step-log"])
traci.simulationStep()  # step 0: SUMO inserts the vehicles where FCD step 0 has them
for vid in traci.vehicle.getIDList():
    traci.vehicle.setSpeedMode(vid, 0)  # no safe-speed or deceleration checks: the replay is the truth
deviation = 0.0
for vehicles in steps[1:]:
    for vid, x, y, angle, speed in vehicles:
        traci.vehicle.setSpeed(vid, speed)
        traci.vehicle.moveToXY(vid, "", -1, x, y, angle, keepRoute=2)
    traci.simulationStep()
    if check:
        for vid, x, y, _, _ in vehicles:
            px, py = traci.vehicle.getPosition(vid)
            deviation = max(deviation, abs(px - x), abs(py - y))
traci.close()
print(f"replayed {len(steps)} steps" + (f", max position deviation {deviation:.3g} m" if check else ""))
'''


def start_recorded(libsumo, folder: Path, net: Path, routes: Path, dt: float, ballistic: bool, ids: list[str],
                   processing: dict[str, str] | None = None) -> None:
    """Start SUMO on ``run.sumocfg`` written in ``folder`` (net, routes, step, ``processing``
    options; default: no collision handling), with FCD output and the replay script beside
    it, and take the insertion step: the vehicles ``ids`` appear where platoonlab starts them."""
    processing = {"collision.action": "none", **(processing or {})}
    processing["step-method.ballistic"] = "true" if ballistic else "false"
    config = folder / "run.sumocfg"
    config.write_text(
        '<configuration>\n'
        f'  <input>\n    <net-file value="{net.name}"/>\n    <route-files value="{routes.name}"/>\n  </input>\n'
        f'  <time>\n    <step-length value="{text(dt)}"/>\n  </time>\n'
        '  <processing>\n' + "".join(f'    <{k} value="{v}"/>\n' for k, v in processing.items())
        + '  </processing>\n</configuration>\n')
    (folder / "replay.py").write_text(REPLAY)
    libsumo.start(["sumo", "-c", str(config), "--no-step-log", "--no-warnings", "--duration-log.disable",
                   "--fcd-output", str(folder / "fcd.xml")])
    libsumo.simulationStep()  # insertion: the vehicles appear where platoonlab starts them
    missing = set(ids) - set(libsumo.vehicle.getIDList())
    if missing:
        libsumo.close()
        raise RuntimeError(f"SUMO did not insert {sorted(missing)}: check the route and the start positions")


@dataclass(frozen=True)
class SumoBackend:
    net: Path | None = None  # a user's network, or None for the generated straight road
    route: tuple[str, ...] = ()  # edge ids of the route on a user's network
    depart_offset: float | None = None  # lane position of the leader at t = 0 [m]


class SumoPlant:
    """A plant for :func:`platoonlab.engine.simulate` (one run at a time)."""

    takes_raw_command = True

    def __init__(self, model: Model, backend: SumoBackend, folder: Path, ballistic: bool):
        import libsumo

        if np.any(model.initial[2] != 0):
            from ...core.errors import InputError

            raise InputError("SUMO inserts every vehicle with zero acceleration", field="platoon.initial.acceleration")
        self.libsumo = libsumo
        folder.mkdir(parents=True, exist_ok=True)
        if backend.net is None:
            net, edges = straight_road(folder), ["road"]
            offset = ROAD_OFFSET if backend.depart_offset is None else backend.depart_offset
        else:
            net = folder / backend.net.name
            shutil.copyfile(backend.net, net)
            edges = list(backend.route)
            offset = -float(model.initial[0].min()) + 1.0 if backend.depart_offset is None else backend.depart_offset
        self.offset = offset
        self.straight = backend.net is None
        self._initial = model.initial[0].copy()
        routes = write_routes(model, folder / "platoon.rou.xml", edges, offset)
        dt = model.grid.dt
        self.ids = vehicle_ids(model.vehicles.n)
        self.reference = PlexeEuler(model.vehicles.lag, dt, model.vehicles.u_min, model.vehicles.u_max, ballistic)
        start_recorded(libsumo, folder, net, routes, dt, ballistic, self.ids)
        for vid in self.ids:
            libsumo.vehicle.setParameter(vid, "carFollowModel.ccac", "1")  # a CC controller: ccfa applies
        self._start = [libsumo.vehicle.getDistance(v) for v in self.ids]

    def command(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.reference.command(state, u)

    def advance(self, state, u_raw, u_cmd, lag_w) -> np.ndarray:
        ls = self.libsumo
        u = u_raw if lag_w is None else u_raw + lag_w
        for i, vid in enumerate(self.ids):
            ls.vehicle.setParameter(vid, "carFollowModel.ccfa", f"1:{text(u[0, i])}")
        ls.simulationStep()
        out = np.empty((1, len(self.ids), 3))
        for i, vid in enumerate(self.ids):
            out[0, i, 0] = self.position(i, vid)
            out[0, i, 1] = ls.vehicle.getSpeed(vid)
            out[0, i, 2] = ls.vehicle.getAcceleration(vid)
        return out

    def position(self, i: int, vid: str) -> float:
        """Along the route, in platoonlab's coordinates: on the generated road the lane
        position itself (exact), elsewhere the distance driven since t = 0."""
        if self.straight:
            return self.libsumo.vehicle.getLanePosition(vid) - self.offset
        return self.libsumo.vehicle.getDistance(vid) - self._start[i] + self._initial[i]

    def close(self) -> None:
        self.libsumo.close()
