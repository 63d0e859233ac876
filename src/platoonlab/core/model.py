"""What the engines take and give: the :class:`Model` (everything a run needs, as plain
arrays, built by scenario/build.py) and the :class:`SimResult` (the recorded trajectories).
The engines that turn one into the other are in :mod:`platoonlab.engine`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .collisions import CollisionEvent
from .history import ACC, CTL, POS, SPD
from .timegrid import TimeGrid


@dataclass(frozen=True)
class PrescribedConfig:
    laws: list  # one delay law per link


@dataclass(frozen=True)
class Model:
    """Everything the loop needs, as plain arrays (validated before it is built)."""

    grid: TimeGrid
    vehicles: object  # vehicles.dynamics.VehicleParams
    integrator: str
    initial: np.ndarray  # (3, N): position [m], speed [m/s], acceleration [m/s^2]
    leader_speed: np.ndarray  # (K+1,) v_ref [m/s]
    leader_accel: np.ndarray  # (K+1,) a_ref [m/s^2]
    leader_gain: float  # k_v [1/s]
    disturbance: np.ndarray  # (K+1, N) w_i(t) on a_i'
    links: object  # network.topology.Links
    network: object  # network.beacons.BeaconConfig, or PrescribedConfig
    controller: object
    desired_gap: Callable[[np.ndarray], np.ndarray]  # follower speeds -> desired gaps [m]
    radar_noise: object = None  # control.sensors.RadarNoise, or None
    attacks: list = field(default_factory=list)  # platoonlab.attacks objects
    engine: str = "compiled"  # "compiled" (falls back to "numpy" where it cannot run) or "numpy"
    envelope: object = None  # control.envelope.Envelope: a cap on every follower's command, or None


@dataclass
class SimResult:
    """Recorded trajectories (R = number of recorded instants)."""

    time: np.ndarray  # (R,)
    states: np.ndarray  # (R, B, N, 4): position [m], speed [m/s], acceleration [m/s^2], control [m/s^2]
    age: np.ndarray  # (R, B, E) information age [s]
    link_records: dict[str, np.ndarray]  # per-link controller quantities (R, B, E), e.g. adaptive gains
    min_gap: np.ndarray  # (B, N-1) smallest bumper gap over every step [m]
    collisions: list[CollisionEvent] = field(default_factory=list)
    model: Model | None = None
    # Per-vehicle controller quantities (R, B, N), e.g. the DMPC's mode and cost; empty for
    # controllers without ``vehicle_records``.
    vehicle_records: dict[str, np.ndarray] = field(default_factory=dict)
    engine: str = "numpy"  # which implementation ran: "compiled" or "numpy"
    radio: object = None  # an 802.11p channel's per-link counts (network/radio/stats.py), else None

    @property
    def gains(self) -> np.ndarray | None:
        """(R, B, E, 3) adaptive gains (rho, beta, gamma), if the controller has them."""
        if not all(name in self.link_records for name in ("rho", "beta", "gamma")):
            return None
        return np.stack([self.link_records[name] for name in ("rho", "beta", "gamma")], axis=-1)

    @property
    def position(self) -> np.ndarray:
        """(R, B, N) [m], front bumper."""
        return self.states[..., POS]

    @property
    def speed(self) -> np.ndarray:
        return self.states[..., SPD]

    @property
    def acceleration(self) -> np.ndarray:
        return self.states[..., ACC]

    @property
    def control(self) -> np.ndarray:
        """Command after saturation, held over the step that follows [m/s^2]."""
        return self.states[..., CTL]

    @property
    def gap(self) -> np.ndarray:
        """Bumper-to-bumper gap of each follower to its predecessor (R, B, N-1) [m]."""
        length = self.model.vehicles.length
        return self.position[:, :, :-1] - length[:-1] - self.position[:, :, 1:]

    @property
    def spacing_error(self) -> np.ndarray:
        """gap - desired gap of each follower (R, B, N-1) [m]; positive = too far back."""
        return self.gap - self.model.desired_gap(self.speed[:, :, 1:])
