"""The closed-loop tick, vectorized over runs B and vehicles N.

Each step k:  record state -> beacons/channel (or prescribed delays) -> link view ->
controller -> leader command -> saturation -> collision check -> integrator.
The beacon of step k carries the state at t_k and the command applied over the previous
step (the newest command a vehicle has actuated when it samples its beacon).

Two implementations of this one specification (docs/engine.md): :func:`simulate_numpy`,
the reference, written with numpy over (B, N) and (B, E) arrays, and the compiled tick
(:mod:`platoonlab.core.compiled`, Numba), which runs the same arithmetic in the same
order one run at a time. :func:`simulate` picks one (``Model.engine``) and records which
ran in ``SimResult.engine``; tests hold the two together to 1e-12 m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..attacks import split_attacks
from ..attacks.actuator import actuator_offsets
from ..attacks.channel import ChannelAttacks
from ..attacks.payload import PayloadAttacks
from ..control.sensors import Radar, RadarNoise
from ..network.beacons import BeaconConfig, BeaconNetwork
from ..network.prescribed import PrescribedDelays
from ..network.topology import Links
from ..vehicles.dynamics import VehicleParams, make_integrator
from .collisions import CollisionEvent, CollisionMonitor  # noqa: F401 (re-exported)
from .history import ACC, CTL, POS, SPD, StateHistory
from .rng import RunKey
from .timegrid import TimeGrid


@dataclass(frozen=True)
class PrescribedConfig:
    laws: list  # one delay law per link


@dataclass(frozen=True)
class Model:
    """Everything the loop needs, as plain arrays (validated before it is built)."""

    grid: TimeGrid
    vehicles: VehicleParams
    integrator: str
    initial: np.ndarray  # (3, N): position [m], speed [m/s], acceleration [m/s^2]
    leader_speed: np.ndarray  # (K+1,) v_ref [m/s]
    leader_accel: np.ndarray  # (K+1,) a_ref [m/s^2]
    leader_gain: float  # k_v [1/s]
    disturbance: np.ndarray  # (K+1, N) w_i(t) on a_i'
    links: Links
    network: BeaconConfig | PrescribedConfig
    controller: object
    desired_gap: Callable[[np.ndarray], np.ndarray]  # follower speeds -> desired gaps [m]
    radar_noise: RadarNoise | None = None
    attacks: list = field(default_factory=list)  # platoonlab.attacks objects
    engine: str = "compiled"  # "compiled" (falls back to "numpy" where it cannot run) or "numpy"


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


def simulate(model: Model, keys: list[RunKey], progress: Callable[[int], None] | None = None,
             plant=None) -> SimResult:
    """Run the scenario for every replica in ``keys`` on the engine ``model.engine`` asks for.

    The compiled tick runs when asked for and able to: Numba is importable, the
    controller has a compiled kernel (a user's Python controller has none) and no
    ``plant`` replaces the integrator. Otherwise the numpy loop runs; Numba missing is
    said once as a warning. ``result.engine`` records which ran.
    """
    if model.engine == "compiled" and plant is None:
        from . import compiled

        if compiled.can_run(model):
            return compiled.simulate(model, keys, progress)
    return simulate_numpy(model, keys, progress, plant)


def simulate_numpy(model: Model, keys: list[RunKey], progress: Callable[[int], None] | None = None,
                   plant=None) -> SimResult:
    """The reference loop: every replica in ``keys`` at once, vectorized over runs.

    ``plant`` replaces the integrator that moves the vehicles (e.g. SUMO, from the
    adapters); it has the integrator's ``command`` and ``advance``.
    """
    grid, veh = model.grid, model.vehicles
    n_runs, n = len(keys), veh.n
    dt, K = grid.dt, grid.n_steps

    state = np.zeros((n_runs, n, 4))  # [r, v, a, u]; u = command applied over the previous step
    state[..., :3] = model.initial.T
    payload, channel, actuator = split_attacks(model.attacks)
    payload_attacks = PayloadAttacks(payload, model.links.sender, keys, dt) if payload else None
    if isinstance(model.network, BeaconConfig):
        channel_attacks = ChannelAttacks(channel, model.links.receiver, keys, dt, K) if channel else None
        network = BeaconNetwork(model.network, model.links, keys, dt, state, K, payload_attacks, channel_attacks)
    else:
        network = PrescribedDelays(model.network.laws, model.links, keys, dt, K, payload_attacks)
    history = StateHistory(network.history_depth, state)
    state = history.slot(0)
    integrator = make_integrator(model.integrator, veh, dt) if plant is None else plant
    takes_raw = getattr(integrator, "takes_raw_command", False)
    controller = model.controller
    ctrl_state = controller.init(n_runs)
    radar = Radar(veh.length, keys, model.radar_noise)
    needs_radar = getattr(controller, "needs_radar", False)
    # Disturbance enters as u_eff = u + T w (dynamics module docstring).
    lag_w = model.disturbance * veh.lag if model.disturbance.any() else np.zeros((1, n))  # (1, N): none
    if actuator:  # spoofing: an offset on the actuated acceleration command
        lag_w = lag_w + actuator_offsets(actuator, grid.time, n)
    has_disturbance = bool(np.any(lag_w))
    leader_u = model.leader_accel + model.leader_gain * model.leader_speed  # minus k_v v_0 at run time

    rec_steps = grid.record_steps
    every = grid.record_every
    E = model.links.size
    states = np.empty((rec_steps.size, n_runs, n, 4))
    ages = np.empty((rec_steps.size, n_runs, E))
    record_names = tuple(getattr(controller, "link_records", ()))
    records = np.empty((rec_steps.size, len(record_names), n_runs, E)) if record_names else None
    vehicle_names = tuple(getattr(controller, "vehicle_records", ()))
    per_vehicle = np.empty((rec_steps.size, len(vehicle_names), n_runs, n)) if vehicle_names else None
    collisions = CollisionMonitor(n_runs, veh.length, dt)
    progress_every = max(1, K // 100)

    for k in range(K + 1):
        # ``state`` is the history's slot of step k (its control field: u_{k-1}); the
        # integrator writes each new state straight into the next slot.
        view = network.step(k, history)
        sensors = radar.measure(state, k * dt) if needs_radar else radar.own_only(state, k * dt)
        u, ctrl_state = controller.step(view, sensors, ctrl_state)
        u[:, 0] = leader_u[k] - model.leader_gain * state[:, 0, SPD]
        u_raw = u.copy() if takes_raw else u  # only a plant with its own command path needs it
        u = integrator.command(state, u)  # saturation, as the integrator's vehicle applies it

        collisions.record(state[..., POS])
        if k % every == 0:
            row = k // every
            states[row] = state
            states[row, ..., CTL] = u
            view.age_into(ages[row])
            if records is not None:
                records[row] = controller.link_values(ctrl_state)
            if per_vehicle is not None:
                per_vehicle[row] = controller.vehicle_values(ctrl_state)
        if k < K:
            # The history keeps u_{k-1} at step k: the integrator gets the commands apart.
            following = history.slot(k + 1)
            following[..., :3] = integrator.advance(state, u_raw, u, lag_w[k] if has_disturbance else None)
            following[..., CTL] = u
            state = following
        if progress is not None and k % progress_every == 0:
            progress(k)

    collisions.flush()
    link_records = {name: records[:, q] for q, name in enumerate(record_names)}
    vehicle_records = {name: per_vehicle[:, q] for q, name in enumerate(vehicle_names)}
    return SimResult(time=rec_steps * dt, states=states, age=ages, link_records=link_records,
                     min_gap=collisions.min_gap,
                     collisions=collisions.events, model=model, vehicle_records=vehicle_records, engine="numpy",
                     radio=network.radio_stats() if hasattr(network, "radio_stats") else None)
