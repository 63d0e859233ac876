"""Cross-check: with no manoeuvre, the manoeuvre loop is the fixed-platoon tick. A CACC
platoon run by it and by both engines (numpy reference and compiled) on the same
beacons gives the same trajectories."""

import dataclasses

import numpy as np
import pytest

from platoonlab.core.rng import run_keys
from platoonlab.engine import simulate as simulate_fixed
from platoonlab.manoeuvres import builtin, simulate
from platoonlab.manoeuvres.fixed import fixed_model


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_without_manoeuvres_the_loop_is_the_fixed_cacc_platoon(engine):
    base = builtin("split")  # 6 vehicles; the leader brakes and recovers so that the platoon moves
    steps = 2000
    speed = np.full(steps + 1, base.speed[0])
    speed[500:1000] = np.linspace(base.speed[0], 15.0, 500)
    speed[1000:] = 15.0
    accel = np.gradient(speed, base.dt)
    setup = dataclasses.replace(base, duration=steps * base.dt, manoeuvres=(), leader_speed=speed,
                                leader_accel=accel, latency=0.05)
    ours = simulate(setup, run_keys(5, 2))
    fixed = simulate_fixed(fixed_model(setup, engine), run_keys(5, 2))
    assert fixed.engine == engine
    moved = np.abs(np.diff(fixed.states[:, 0, 1:, 2], axis=0)).max()
    assert moved > 0.01  # the followers' accelerations change: a real test of the law
    np.testing.assert_allclose(ours.states[..., :3], fixed.states[..., :3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.states[..., 3], fixed.states[..., 3], rtol=0, atol=1e-9)


def test_the_fixed_model_gives_every_row_the_compiled_kernel_packs():
    from platoonlab.control.plexe_kernels import PARAM
    from platoonlab.manoeuvres import fixed

    assert set(fixed._UNUSED) | {"spacing"} == set(PARAM)
