"""The safety envelope (control/envelope.py, docs/safety.md): its stopping-distance bounds
against the lag's closed-form trajectory, its guarantee under a predecessor braking at its
worst, and the built-in it is measured on."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from platoonlab.control.envelope import Envelope, stopping_lower, stopping_upper
from platoonlab.core.rng import run_keys
from platoonlab.engine import simulate
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

from ..helpers import model_of, scenario


def _exact_stop(v, a, lag, b):
    """Stopping distance of tau a' = -b - a from (v, a): the closed form of docs eq. S1."""
    excess = a + b
    speed = lambda t: v - b * t + excess * lag * (1 - np.exp(-t / lag))  # noqa: E731
    t_stop = brentq(speed, 0.0, (v + excess * lag) / b + 1e-9)
    return v * t_stop - b * t_stop ** 2 / 2 + excess * lag * (t_stop - lag * (1 - np.exp(-t_stop / lag)))


def test_stopping_bounds_hold_the_closed_form_and_are_tight():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        lag, b = rng.uniform(0.01, 1.0), rng.uniform(1.0, 10.0)
        v, a = rng.uniform(0.1, 40.0), rng.uniform(-b, 3.0)
        exact = _exact_stop(v, a, lag, b)
        upper, lower = stopping_upper(v, a, lag, b), stopping_lower(v, a, lag, b)
        assert lower - 1e-9 <= exact <= upper + 1e-9
        if v > 3 * b * lag:  # a stop longer than 3 lags: the bounds differ by the lag's tail only
            assert upper - lower < 0.05 * exact


def test_no_lag_is_the_kinematic_stop():
    assert stopping_upper(20.0, 0.0, 0.0, 8.0) == pytest.approx(20.0 ** 2 / 16.0)
    assert stopping_lower(20.0, 0.0, 0.0, 8.0) == pytest.approx(20.0 ** 2 / 16.0)


def _braking_pair(follower_decel: float, ahead_decel: float, gap: float, speed: float, envelope: bool):
    """Leader braking at ``ahead_decel`` from ``speed``; one follower (limit follower_decel)
    whose law never brakes by itself: CACC whose links are always "stale" and whose
    fallback holds the last applied command (0 until the envelope caps it)."""
    data = scenario(**{
        "simulation.duration": 20.0, "simulation.engine": "numpy", "platoon.followers": 1,
        "platoon.u_min": [-ahead_decel, -follower_decel],
        "leader": {"type": "emergency-braking", "speed": speed, "t_brake": 2.0, "decel": ahead_decel},
        "controller": {"type": "cacc", "spacing": gap, "fallback": {"kind": "hold", "max_age": 1e-6}},
    })
    del data["spacing"]
    if envelope:
        data["safety"] = {"envelope": "stopping-distance", "standstill": 1.0, "gain": 10.0}
    model = model_of(data)
    result = simulate(model, run_keys(0, 1))
    return model, result


@pytest.mark.parametrize("follower_decel, ahead_decel", [(9.0, 9.0), (4.0, 9.0), (6.0, 8.0)])
def test_envelope_keeps_the_standstill_gap_behind_a_predecessor_braking_at_its_worst(follower_decel, ahead_decel):
    """Whatever the law, a follower that starts with a margin >= 0 stays >= standstill -
    v dt behind (docs eq. S3: the reaction step is in the margin). The follower that brakes
    less than its predecessor (4 vs 9) needs the larger gap it is given."""
    speed, v_dt = 25.0, 25.0 * 0.01
    # the gap at which the margin is 0 at equal speeds, a = 0, plus 2 m
    gap = 1.0 + v_dt + stopping_upper(speed, 0.0, 0.5, follower_decel) - stopping_lower(speed, 0.0, 0.5, ahead_decel) + 2
    _, without = _braking_pair(follower_decel, ahead_decel, gap, speed, envelope=False)
    _, with_envelope = _braking_pair(follower_decel, ahead_decel, gap, speed, envelope=True)
    assert without.min_gap.min() < 0.0  # the law alone collides: the envelope is what saves it
    assert with_envelope.min_gap.min() >= 1.0 - v_dt


def test_envelope_leaves_nominal_following_alone():
    """At the steady 5 m of resilient-nominal-lpf, the cap never binds: same trajectories."""
    loaded = load("resilient-nominal-lpf", ["simulation.duration=20"])
    plain = simulate(build_model(loaded), run_keys(1, 2))
    loaded = load("resilient-nominal-lpf", ["simulation.duration=20", 'safety={envelope="stopping-distance"}'])
    capped = simulate(build_model(loaded), run_keys(1, 2))
    np.testing.assert_array_equal(plain.states, capped.states)


def test_envelope_is_the_same_on_both_engines():
    sets = ["simulation.duration=65", "runs=2"]
    results = {}
    for engine in ("numpy", "compiled"):
        loaded = load("resilient-sinusoid-braking-lpf-envelope", sets + [f"simulation.engine={engine}"])
        results[engine] = simulate(build_model(loaded), run_keys(loaded.scenario.seed, 2))
        assert results[engine].engine == engine
    np.testing.assert_allclose(results["numpy"].states, results["compiled"].states, rtol=0, atol=1e-12)


def test_resilient_platoon_sinusoid_then_braking_collides_without_and_not_with_the_envelope():
    """20 seeds of each (benchmarks/safety.py runs 100)."""
    outcome = {}
    for name in ("resilient-sinusoid-braking-lpf", "resilient-sinusoid-braking-lpf-envelope"):
        loaded = load(name, [])
        result = simulate(build_model(loaded), run_keys(loaded.scenario.seed, 20))
        outcome[name] = (len({e.run for e in result.collisions}), result.min_gap.min())
    assert outcome["resilient-sinusoid-braking-lpf"][0] >= 15
    runs, min_gap = outcome["resilient-sinusoid-braking-lpf-envelope"]
    assert runs == 0 and min_gap > 0.5


def test_envelope_refuses_a_vehicle_that_cannot_brake():
    from platoonlab.core.errors import InputError

    data = scenario(**{"platoon.u_min": [-9.0, -9.0, 0.5, -9.0], "platoon.u_max": 2.5})
    data["safety"] = {"envelope": "stopping-distance"}
    with pytest.raises(InputError, match="u_min"):
        model_of(data)


def test_margin_of_a_hand_computed_state():
    """Two vehicles at 20 m/s, 30 m apart (front to front, 4 m long), no lag: m = 26 - 1 -
    0.2 - 400/16 + 400/18."""
    env = Envelope(standstill=1.0, gain=10.0, lag=np.zeros(2), decel=np.array([9.0, 8.0]),
                   ahead_decel=np.array([np.inf, 9.0]), length=np.full(2, 4.0), dt=0.01)
    state = np.zeros((1, 2, 4))
    state[0, :, 0] = [30.0, 0.0]
    state[0, :, 1] = 20.0
    assert env.margin(state)[0, 0] == pytest.approx(26.0 - 1.0 - 0.2 - 400 / 16 + 400 / 18)
    u = np.array([[0.0, 2.0]])
    capped = env.apply(state, u)
    m = 26.0 - 1.0 - 0.2 - 400 / 16 + 400 / 18
    assert capped[0, 1] == pytest.approx(min(2.0, max(-8.0 + 10.0 * m, -8.0)))
    assert u[0, 1] == 2.0  # the law's array is left alone
