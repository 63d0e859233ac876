"""The discretizations against closed forms and the matrix exponential."""

import numpy as np
import pytest
from scipy.linalg import expm

from platoonlab.vehicles.dynamics import PlexeEuler, ZeroOrderHold


def augmented_expm(lag: float, dt: float) -> np.ndarray:
    """exp([[A, B], [0, 0]] dt) for the lag model: its blocks are (Ad, Bd) of the ZOH."""
    m = np.zeros((4, 4))
    m[0, 1] = m[1, 2] = 1.0
    m[2, 2] = -1.0 / lag
    m[2, 3] = 1.0 / lag
    return expm(m * dt)


@pytest.mark.parametrize("lag", [0.05, 0.2, 0.5, 1.3])
@pytest.mark.parametrize("dt", [0.001, 0.01, 0.1, 0.5])
def test_zoh_equals_matrix_exponential(lag, dt):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 5, 1))  # r, v, a for 5 runs
    u = rng.normal(size=(5, 1))
    phi = augmented_expm(lag, dt)
    expected = np.einsum("ij,jb->ib", phi, np.vstack([x[:, :, 0], u[:, 0]]))[:3]
    zoh = ZeroOrderHold(np.array([lag]), dt)
    got = zoh.linear_step(np.concatenate([x[:, :, 0].T, u], axis=1)[:, None, :])[:, 0, :].T  # no standstill
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_zoh_step_response_of_the_lag_is_exact_over_many_steps():
    # a(t) = u (1 - exp(-t/T)), v(t) = u (t - T (1 - exp(-t/T))) from rest.
    lag, dt, u = 0.5, 0.01, 2.0
    zoh = ZeroOrderHold(np.array([lag]), dt)
    state = np.array([[[0.0, 0.0, 0.0, u]]])
    for _ in range(300):
        state[..., :3] = zoh.step(state)
    r, v, a = state[..., 0], state[..., 1], state[..., 2]
    t = 300 * dt
    e = np.exp(-t / lag)
    assert a[0, 0] == pytest.approx(u * (1 - e), rel=1e-12)
    assert v[0, 0] == pytest.approx(u * (t - lag * (1 - e)), rel=1e-12)
    assert r[0, 0] == pytest.approx(u * (t * t / 2 - lag * t + lag * lag * (1 - e)), rel=1e-10)


def test_plexe_lag_is_the_discrete_first_order_filter():
    # a_k = u (1 - (T/(T+dt))^k) for the SUMO/PLEXE update a+ = a + dt/(T+dt)(u - a).
    lag, dt, u = 0.5, 0.1, 1.5
    plexe = PlexeEuler(np.array([lag]), dt, np.array([-9.0]), np.array([2.5]))
    state = np.array([[[0.0, 10.0, 0.0, u]]])
    for _ in range(20):
        r_prev, v_prev = state[..., 0].copy(), state[..., 1].copy()
        state[..., :3] = plexe.step(state)
        r, v, a = state[..., 0], state[..., 1], state[..., 2]
        assert v[0, 0] == pytest.approx(v_prev[0, 0] + dt * a[0, 0])  # speed from the new acceleration
        assert r[0, 0] == pytest.approx(r_prev[0, 0] + dt * v[0, 0])  # Euler position from the new speed
    assert a[0, 0] == pytest.approx(u * (1 - (lag / (lag + dt)) ** 20), rel=1e-9)


def test_plexe_ballistic_uses_the_mean_speed_and_never_reverses():
    plexe = PlexeEuler(np.array([0.5]), 0.1, np.array([-9.0]), np.array([2.5]), ballistic=True)
    nxt = plexe.step(np.array([[[0.0, 0.1, 0.0, -9.0]]]))
    r1, v1, a1 = nxt[..., 0], nxt[..., 1], nxt[..., 2]
    assert v1[0, 0] == 0.0  # would be negative: clamped like SUMO
    assert r1[0, 0] == pytest.approx(0.1 * (0.1 + 0.0) / 2)
    assert a1[0, 0] == pytest.approx(-0.1 / 0.1)  # the realized acceleration, not the engine's


def test_plexe_engine_is_clamped_to_the_type_limits_but_the_command_only_above():
    plexe = PlexeEuler(np.array([0.5, 0.5]), 0.1, np.array([-9.0, -9.0]), np.array([2.5, 2.5]))
    state = np.array([[[0.0, 20.0, 0.0, 0.0], [-10.0, 20.0, -8.0, 0.0]]])
    command = plexe.command(state, np.array([[5.0, -30.0]]))
    # Upper bound from the type's acceleration; below, only v + dt u >= 0 binds (-30 passes).
    np.testing.assert_allclose(command, [[2.5, -30.0]])
    state[..., 3] = command
    nxt = plexe.step(state)
    # Follower: alpha u + (1 - alpha) a = (-30 - 5 * 8) / 6 < -9: the engine gives -9.
    assert nxt[0, 1, 2] == pytest.approx(-9.0)
