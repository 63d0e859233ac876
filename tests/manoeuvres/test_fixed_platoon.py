"""Cross-check: with no manoeuvre, the manoeuvre loop is the fixed-platoon tick. A CACC
platoon run by it and by both engines (numpy reference and compiled) on the same
beacons gives the same trajectories."""

import dataclasses

import numpy as np
import pytest

from platoonlab.control.plexe import Cacc
from platoonlab.core.model import Model
from platoonlab.core.rng import run_keys
from platoonlab.core.timegrid import TimeGrid
from platoonlab.engine.compiled.plexe import PARAM
from platoonlab.engine import simulate as simulate_fixed
from platoonlab.manoeuvres import builtins, simulate
from platoonlab.manoeuvres.loop import beacon_config
from platoonlab.network.topology import Links, adjacency
from platoonlab.vehicles.dynamics import VehicleParams


def _fixed_model(setup, engine):
    n = setup.n
    links = Links.from_adjacency(adjacency("lpf", n))
    laws = setup.laws
    params = {name: np.full(n, getattr(laws, name)) for name in ("spacing", "c1", "xi", "omega_n")}
    # The rest of the compiled kernel's parameter rows (unused by CACC without fall-back).
    params.update({name: np.full(n, 1.0) for name in PARAM if name not in params})
    params["use_controller_acceleration"] = np.ones(n, bool)
    grid = TimeGrid(dt=setup.dt, n_steps=setup.n_steps, record_every=setup.record_every)
    initial = np.stack([setup.position, setup.speed, np.zeros(n)])
    network = beacon_config(setup, links.size)
    return Model(grid=grid, vehicles=VehicleParams(setup.lag, setup.length, setup.u_min, setup.u_max),
                 integrator="zoh", initial=initial, leader_speed=setup.leader_speed, leader_accel=setup.leader_accel,
                 leader_gain=setup.leader_gain, disturbance=np.zeros((setup.n_steps + 1, n)), links=links,
                 network=network, controller=Cacc(links, params, setup.dt),
                 desired_gap=lambda v: np.full(v.shape, laws.spacing), engine=engine)


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_without_manoeuvres_the_loop_is_the_fixed_cacc_platoon(engine):
    base = builtins.split()  # 6 vehicles; the leader brakes and recovers so that the platoon moves
    steps = 2000
    speed = np.full(steps + 1, builtins.SPEED)
    speed[500:1000] = np.linspace(builtins.SPEED, 15.0, 500)
    speed[1000:] = 15.0
    accel = np.gradient(speed, base.dt)
    setup = dataclasses.replace(base, duration=steps * base.dt, manoeuvres=(), leader_speed=speed,
                                leader_accel=accel, latency=0.05)
    ours = simulate(setup, run_keys(5, 2))
    fixed = simulate_fixed(_fixed_model(setup, engine), run_keys(5, 2))
    assert fixed.engine == engine
    moved = np.abs(np.diff(fixed.states[:, 0, 1:, 2], axis=0)).max()
    assert moved > 0.01  # the followers' accelerations change: a real test of the law
    np.testing.assert_allclose(ours.states[..., :3], fixed.states[..., :3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.states[..., 3], fixed.states[..., 3], rtol=0, atol=1e-9)
