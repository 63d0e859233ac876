"""Software-in-the-loop plant: the vehicle's own model, integrated as the engine does.

The engine's integrators (vehicles/dynamics.py) are elementwise over the vehicle axis with
per-vehicle parameters, so one vehicle's row is the same arithmetic on the parameters of
that vehicle alone: ``command`` (saturation) then ``advance`` over one step dt, with the
scenario's disturbance entering as u + T w (core/engine.py). The plant's time is the step
count: a late tick delays the step in wall-clock time, not its arithmetic.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.history import CTL
from ..vehicles.dynamics import PlexeEuler, VehicleParams, make_integrator


def one_vehicle(vehicles: VehicleParams, i: int) -> VehicleParams:
    """The parameters of vehicle i alone (every per-vehicle array sliced to [i:i+1])."""
    def cut(obj):
        values = {}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, np.ndarray) and value.shape[:1] == (vehicles.n,):
                value = value[i:i + 1].copy()
            elif dataclasses.is_dataclass(value):
                value = cut(value)
            values[f.name] = value
        return dataclasses.replace(obj, **values)
    return cut(vehicles)


class SimPlant:
    """Vehicle i's state (1, 1, 4) [r, v, a, u_prev], moved one step per call."""

    def __init__(self, model, i: int):
        self.i = i
        self.integrator = make_integrator(model.integrator, one_vehicle(model.vehicles, i), model.grid.dt)
        if isinstance(self.integrator, PlexeEuler):  # its column 0 is this vehicle, a leader only if i == 0
            self.integrator.first_is_leader = i == 0
        self.takes_raw = getattr(self.integrator, "takes_raw_command", False)
        self.state = np.zeros((1, 1, 4))
        self.state[0, 0, :3] = model.initial[:, i]
        lag_w = model.disturbance[:, i] * model.vehicles.lag[i]
        self.lag_w = lag_w if np.any(lag_w) else None

    def command(self, u: float) -> float:
        """The command the vehicle actuates (saturated as the engine's integrator does)."""
        return float(self.integrator.command(self.state, np.array([[u]]))[0, 0])

    def advance(self, k: int, u_raw: float, u_cmd: float) -> None:
        """From step k to k+1 under the command u_cmd held over the step."""
        w = None if self.lag_w is None else np.array([[self.lag_w[min(k, self.lag_w.size - 1)]]])
        nxt = self.integrator.advance(self.state, np.array([[u_raw]]), np.array([[u_cmd]]), w)
        self.state[..., :3] = nxt[..., :3]
        self.state[..., CTL] = u_cmd
