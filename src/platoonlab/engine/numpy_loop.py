"""The numpy loop: the closed-loop tick vectorized over runs B and vehicles N.

Each step k:  record state -> beacons/channel (or prescribed delays) -> link view ->
controller -> safety envelope (if any) -> leader command -> saturation -> collision check
-> integrator.
The beacon of step k carries the state at t_k and the command applied over the previous
step (the newest command a vehicle has actuated when it samples its beacon).

Two loops over this one specification (docs/engine.md): :func:`simulate_numpy`, with
numpy over (B, N) and (B, E) arrays, and the compiled tick (:mod:`platoonlab.engine.compiled`,
Numba), one run at a time. Both run the same law and integrator kernels (control/*_kernels.py,
vehicles/plant_kernels.py), radar, prescribed-delay read, payload attacks
(attacks/payload_kernels.py) and collision check; the beacon view and recording are written
in each, in the same order, and tests hold the two together to the last bit.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..attacks import split_attacks
from ..attacks.actuator import actuator_offsets
from ..attacks.channel import ChannelAttacks
from ..attacks.payload import PayloadAttacks
from ..control.sensors import Radar
from ..core.collisions import CollisionMonitor
from ..core.history import CTL, POS, SPD, StateHistory
from ..core.model import Model, SimResult
from ..core.rng import RunKey
from ..network.beacons import BeaconConfig, BeaconNetwork
from ..network.prescribed import PrescribedDelays
from ..vehicles.dynamics import make_integrator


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
        if model.envelope is not None:  # the safety stage after the law (control/envelope.py)
            u = model.envelope.apply(state, u)
        u[:, 0] = leader_u[k] - model.leader_gain * state[:, 0, SPD]
        u_raw = u.copy() if takes_raw else u  # only a plant with its own command path needs it
        u = integrator.command(state, u)  # saturation, as the integrator's vehicle applies it

        collisions.record(state)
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
