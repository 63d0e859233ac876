"""SUMO as the deployed vehicles' shared world (``--plant sumo``, docs/deploy.md).

The launcher starts one SUMO server (``sumo --remote-port P --num-clients N``) on the
co-simulation's road and routes (adapters/sumo: a straight one-lane road, one CC vehicle
type per vehicle, the platoon where platoonlab starts it). Every vehicle process is one
TraCI client, ordered by its index: at each step it sets its own vehicle's CC acceleration
(``carFollowModel.ccfa``, SUMO's own command path, engine lag and clamps then move it, as
in the co-simulation) and calls ``simulationStep``, which returns once every client has
asked for it: SUMO advances the world in lockstep with the slowest vehicle process, as a
shared physical world would not wait for anyone, but a simulator must (SUMO serves the
clients in their order, each until its simulationStep: a step's commands are serialized,
every process waits for the others once per step). A process that
dies closes its connection and SUMO goes on without it (its vehicle keeps its last
acceleration); a frozen one holds every other at its next step until it runs again.
"""

from __future__ import annotations

import socket
import subprocess
import time
from pathlib import Path

import numpy as np

from ..adapters.sumo.cosim import ROAD_OFFSET
from ..adapters.sumo.platoon import text, vehicle_ids, write_routes
from ..adapters.sumo.tools import binary, straight_road
from ..core.history import CTL
from ..vehicles.dynamics import PlexeEuler
from .plant_sim import one_vehicle


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class SumoWorld:
    """The SUMO server of a deployed run: its files in ``folder``, FCD output included."""

    def __init__(self, model, n_clients: int, folder: Path):
        if np.any(model.initial[2] != 0):
            from ..core.errors import InputError

            raise InputError("SUMO inserts every vehicle with zero acceleration", field="platoon.initial.acceleration")
        folder.mkdir(parents=True, exist_ok=True)
        net = straight_road(folder)
        routes = write_routes(model, folder / "platoon.rou.xml", ["road"], ROAD_OFFSET)
        dt = text(model.grid.dt)
        config = folder / "run.sumocfg"
        config.write_text(
            '<configuration>\n'
            f'  <input>\n    <net-file value="{net.name}"/>\n    <route-files value="{routes.name}"/>\n  </input>\n'
            f'  <time>\n    <step-length value="{dt}"/>\n  </time>\n'
            '  <processing>\n    <collision.action value="none"/>\n  </processing>\n'
            '</configuration>\n')
        self.port = free_tcp_port()
        self.err = open(folder / "sumo.stderr", "wb")
        self.proc = subprocess.Popen(
            [str(binary("sumo")), "-c", str(config), "--remote-port", str(self.port), "--num-clients", str(n_clients),
             "--no-step-log", "--no-warnings", "--duration-log.disable", "--fcd-output", str(folder / "fcd.xml")],
            stdout=subprocess.DEVNULL, stderr=self.err, start_new_session=True)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.err.close()


class SumoVehiclePlant:
    """Vehicle i's state (1, 1, 4) [r, v, a, u_prev] as SUMO moves it (module docstring).

    ``command`` saturates as SUMO will (PLEXE's speed plan, the plexe-euler integrator's
    formula, as the co-simulation records it); ``advance`` hands SUMO the raw command."""

    def __init__(self, model, i: int, port: int, clients: int):
        import traci

        self.i, self.vid = i, vehicle_ids(model.vehicles.n)[i]
        self.offset = ROAD_OFFSET
        mine = one_vehicle(model.vehicles, i)
        self.reference = PlexeEuler(mine.lag, model.grid.dt, mine.u_min, mine.u_max, False, first_is_leader=i == 0)
        self.state = np.zeros((1, 1, 4))
        self.state[0, 0, :3] = model.initial[:, i]
        lag_w = model.disturbance[:, i] * model.vehicles.lag[i]
        self.lag_w = lag_w if np.any(lag_w) else None
        deadline = time.monotonic() + 60.0
        while True:  # the server may still be starting
            try:
                self.conn = traci.connect(port, numRetries=0, label=f"vehicle{i}")
                break
            except Exception:  # noqa: BLE001 - traci raises FatalTraCIError or a socket error
                if time.monotonic() > deadline:
                    raise RuntimeError(f"no SUMO server on port {port}") from None
                time.sleep(0.05)
        self.conn.setOrder(i + 1)
        # Insertion: every client's first step. SUMO then serves the clients in their order,
        # each until its next simulationStep: nothing more may be sent before the run starts
        # (the first client idle until then would hold every other's command).
        self.conn.simulationStep()
        self.configured = False
        tc = traci.constants
        self.fields = (tc.VAR_LANEPOSITION, tc.VAR_SPEED, tc.VAR_ACCELERATION)

    def command(self, u: float) -> float:
        return float(self.reference.command(self.state, np.array([[u]]))[0, 0])

    def advance(self, k: int, u_raw: float, u_cmd: float) -> None:
        w = 0.0 if self.lag_w is None else float(self.lag_w[min(k, self.lag_w.size - 1)])
        conn = self.conn
        if not self.configured:
            conn.vehicle.setParameter(self.vid, "carFollowModel.ccac", "1")  # a CC controller: ccfa applies
            # Its state comes back with each step's answer: two round trips a step, not five.
            conn.vehicle.subscribe(self.vid, self.fields)
            self.configured = True
        conn.vehicle.setParameter(self.vid, "carFollowModel.ccfa", f"1:{text(u_raw + w)}")
        conn.simulationStep()
        got = conn.vehicle.getSubscriptionResults(self.vid)
        self.state[0, 0, 0] = got[self.fields[0]] - self.offset
        self.state[0, 0, 1] = got[self.fields[1]]
        self.state[0, 0, 2] = got[self.fields[2]]
        self.state[0, 0, CTL] = u_cmd

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001 - the server may have ended first
            pass
