"""The zero-order hold stops a braking vehicle exactly within the step; it never reverses."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.special import lambertw

from platoonlab.vehicles.plant_kernels import standstill as compiled_standstill
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
from platoonlab.vehicles.dynamics import ZeroOrderHold
from platoonlab.vehicles.standstill import zoh_standstill
from tests.engine.agreement import both_engines, largest_differences


def braking_from_rest_of_the_actuator(v0, u, lag):
    """a(0) = 0, u < 0 held: v(t) = v0 + u (t - T (1 - e^{-t/T})) = 0 at
    t* = T (1 + c/T + W0(-e^{-(1 + c/T)})), c = -v0/u (Lambert's W, principal branch)."""
    c = -v0 / u
    t = lag * (1.0 + c / lag + lambertw(-math.exp(-(1.0 + c / lag)), 0).real)
    r = v0 * t + u * (t * t / 2.0 - lag * t + lag * lag * (1.0 - math.exp(-t / lag)))
    return t, r


@pytest.mark.parametrize("v0, u, lag, dt", [(10.0, -3.0, 0.5, 0.01), (2.0, -9.0, 0.2, 0.1), (25.0, -1.0, 1.3, 0.05)])
def test_a_vehicle_braking_under_a_constant_command_stops_where_the_closed_form_says(v0, u, lag, dt):
    t_star, r_star = braking_from_rest_of_the_actuator(v0, u, lag)
    zoh = ZeroOrderHold(np.array([lag]), dt)
    state = np.array([[[0.0, v0, 0.0, u]]])
    stopped_at = None
    for k in range(int(t_star / dt) + 50):
        r, v, a = (float(x) for x in state[0, 0, :3])
        _, _, _, t_in_step = zoh_standstill(r, v, a, u, lag, dt, math.nan, math.nan, math.nan)
        if stopped_at is None and t_in_step > 0.0:
            stopped_at = k * dt + t_in_step
        state[..., :3] = zoh.step(state)
        assert state[0, 0, 1] >= 0.0
    assert stopped_at == pytest.approx(t_star, abs=1e-9)
    assert state[0, 0, 0] == pytest.approx(r_star, abs=1e-9)
    assert state[0, 0, 1] == 0.0 and state[0, 0, 2] == 0.0  # held at rest


def hybrid_reference(r, v, a, u, lag, dt):
    """The step integrated numerically (no closed form): the lag model until v = 0 (an
    event), then at rest with a = 0, driven off again from rest if u > 0."""
    f = lambda t, x: [x[1], x[2], (u - x[2]) / lag]  # noqa: E731
    if v == 0.0 and (a < 0.0 or (a == 0.0 and u <= 0.0)):  # falling from rest: an event at t = 0
        x = np.array([r, 0.0, 0.0])
        if u > 0.0:
            x = solve_ivp(f, (0.0, dt), x, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        return x, 0.0
    stop = lambda t, x: x[1]  # noqa: E731
    stop.terminal, stop.direction = True, -1
    sol = solve_ivp(f, (0.0, dt), [r, v, a], events=stop, rtol=1e-12, atol=1e-14, method="DOP853")
    if sol.t_events[0].size == 0:
        return sol.y[:, -1], None
    t_star = float(sol.t_events[0][0])
    x = np.array([sol.y_events[0][0][0], 0.0, 0.0])
    if u > 0.0 and dt - t_star > 1e-12:
        x = solve_ivp(f, (t_star, dt), x, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
    return x, t_star


def shallow_dip(v, a, u, lag, dt):
    """Whether the lag model's speed, braking (a < 0) against a forward command (u > 0),
    dips below zero within the step by less than 1e-12 m/s. The reference cannot place
    such a stop: its event is located on the solver's dense output, whose error (atol
    1e-14 on a dip a few 1e-15 deep) moves it anywhere in the dip, and the drive-off
    after it with it (hypothesis found v = 1e-291 m/s, a = -2^-24 m/s^2, u = 1 m/s^2: the
    stop is at ~1e-284 s, the reference put it at 6e-8 s)."""
    if not a < 0.0 < u:
        return False
    t = lag * math.log((u - a) / u)  # where the speed is lowest: u + (a - u) e^{-t/T} = 0
    if t >= dt:
        return False
    lowest = v + u * t - lag * math.expm1(-t / lag) * (a - u)
    return -1e-12 < lowest < 0.0


speeds = st.floats(0.0, 3.0)
accels = st.floats(-9.0, 3.0)
commands = st.floats(-9.0, 3.0)
lags = st.floats(0.05, 1.5)
steps = st.sampled_from([0.001, 0.01, 0.05, 0.1])


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # scipy's first-step guess
@settings(max_examples=150, deadline=None)
@given(speeds, accels, commands, lags, steps)
def test_one_step_equals_the_event_located_hybrid_model(v, a, u, lag, dt):
    assume(not shallow_dip(v, a, u, lag, dt))
    zoh = ZeroOrderHold(np.array([lag]), dt)
    got = zoh.step(np.array([[[100.0, v, a, u]]]))[0, 0]
    expected, t_star = hybrid_reference(100.0, v, a, u, lag, dt)
    assert got[1] >= 0.0
    if t_star is not None and 1e-9 < t_star < dt - 1e-9:
        _, _, _, t_got = zoh_standstill(100.0, v, a, u, lag, dt, math.nan, math.nan, math.nan)
        assert t_got == pytest.approx(t_star, abs=1e-9)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_the_dip_below_zero_and_back_is_caught():
    # Braking at 5 mm/s while the command already asks for +5 m/s^2: the plain ZOH speed
    # dips below 0 (to -3.8 mm/s) and ends positive; the vehicle stops instead and drives off.
    lag, dt, v, a, u = 0.1, 0.1, 0.005, -1.0, 5.0
    zoh = ZeroOrderHold(np.array([lag]), dt)
    state = np.array([[[0.0, v, a, u]]])
    assert zoh.linear_step(state)[0, 0, 1] > 0.0  # the plain map ends forward ...
    t = np.linspace(0.0, dt, 1001)
    assert (v + t * u + lag * (1 - np.exp(-t / lag)) * (a - u)).min() < 0.0  # ... after reversing
    got = zoh.step(state)[0, 0]
    expected, t_star = hybrid_reference(0.0, v, a, u, lag, dt)
    assert t_star is not None and 0.0 < t_star < dt
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    assert got[1] > 0.0 and not np.allclose(got, zoh.linear_step(state)[0, 0], atol=1e-6)


@settings(max_examples=300, deadline=None)
@given(speeds, accels, commands, lags, steps)
def test_the_compiled_stop_is_the_numpy_one_to_the_bit(v, a, u, lag, dt):
    zoh = ZeroOrderHold(np.array([lag]), dt)
    r_l, v_l, a_l = zoh.linear_step(np.array([[[5.0, v, a, u]]]))[0, 0]
    args = (5.0, v, a, u, lag, dt, float(r_l), float(v_l), float(a_l))
    assert compiled_standstill(*args) == zoh_standstill(*args)


@pytest.mark.parametrize("name", ["lpf-wltc", "pf-wltc"])
def test_no_vehicle_reverses_over_the_wltc_cycle(name):
    # Before the fix: minimum speeds -0.77 m/s (lpf-wltc) and -3.0 m/s (pf-wltc).
    loaded = load(name)
    res = simulate(build_model(loaded), run_keys(loaded.scenario.seed, 1))
    assert res.speed.min() == 0.0  # stops, and never below
    assert res.time[-1] == pytest.approx(1800.0)


def test_both_engines_stop_the_same_to_the_bit_on_the_wltc_cycle():
    # 0-140 s holds the first stop (from t ~ 99 s); recorded on every step.
    loaded = load("pf-wltc", ["simulation.duration=140", "simulation.record_period=0.01"])
    fast, reference = both_engines(build_model(loaded), run_keys(loaded.scenario.seed, 1))
    stopped = reference.speed[reference.time > 90.0] == 0.0
    assert stopped.any(axis=0).all()  # every vehicle came to rest
    assert all(d == 0.0 for d in largest_differences(fast, reference).values())
