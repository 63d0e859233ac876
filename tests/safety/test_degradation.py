"""The acc-ramp fallback (control/plexe.py, docs/plexe.md "Graceful degradation"): the
ramp's time gap, its bounded deceleration, the rejoin, both engines, and the built-in."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.control.plexe import RAMP_MIN_HEADWAY, STANDSTILL
from platoonlab.core.rng import run_keys
from platoonlab.engine import simulate
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

NAME = "cacc-degradation-braking"
# No braking, every beacon lost from t = 0: the platoon degrades at once and stays degraded.
ALL_LOST = ["leader.t_brake=1000", 'network.loss={type="bernoulli", p=1.0}', "simulation.duration=60"]


def _run(sets, runs=1, engine="compiled"):
    loaded = load(NAME, sets + [f"simulation.engine={engine}"])
    model = build_model(loaded)
    result = simulate(model, run_keys(loaded.scenario.seed, runs))
    assert result.engine == engine
    return model, result


def _gaps(result):
    s = result.states[:, 0]
    return s[:, :-1, 0] - s[:, 1:, 0] - 4.0


def test_ramp_time_gap_starts_at_the_gap_grows_at_rate_and_stops_at_acc_headway():
    """Drive the controller by hand: every link stale from step 0 at the CACC gap, then fresh."""
    model, _ = _run(["simulation.duration=1"], engine="numpy")
    ctl = model.controller
    from platoonlab.control.sensors import Sensors
    from platoonlab.network.view import LinkView

    n, E = model.vehicles.n, model.links.size
    own = np.zeros((1, n, 4))
    own[..., 1] = 25.0
    sensors = Sensors(own=own, gap=np.full((1, n), 5.0), rel_speed=np.zeros((1, n)))
    sensors.gap[:, 0] = np.inf
    copies = np.zeros((4, 1, E))
    copies[1] = 25.0  # the neighbours' beacons: 25 m/s, no acceleration

    def view(age):
        return LinkView(sender=copies, own=copies.copy(), age=np.full((1, E), age))

    stale, fresh = view(10.0 * ctl.fallback.max_age), view(0.0)
    state = ctl.init(1)
    rate, dt, h_acc = ctl.fallback.rate, ctl.dt, ctl.p["acc_headway"][1]
    history = []
    for _ in range(1000):
        _, state = ctl.step(stale, sensors, state)
        history.append(state.h[0, 1])
    h = np.array(history)
    assert h[0] == pytest.approx((5.0 - STANDSTILL) / 25.0 + rate * dt)
    assert np.all(np.diff(h) <= rate * dt + 1e-15) and np.all(np.diff(h) >= 0.0)
    assert h[-1] == pytest.approx(h_acc)
    # fresh again: h shrinks at rejoin_rate, never below the floor, then returns to 0
    sensors.gap[:, 1:] = 30.0  # the gap has opened: the law's cap does not bind
    steps = 0
    while state.h[0, 1] > 0.0:
        before = state.h[0, 1]
        _, state = ctl.step(fresh, sensors, state)
        assert state.h[0, 1] == 0.0 or before - state.h[0, 1] == pytest.approx(ctl.fallback.rejoin_rate * dt)
        assert state.h[0, 1] == 0.0 or state.h[0, 1] >= RAMP_MIN_HEADWAY
        steps += 1
    law_h = (5.0 - STANDSTILL) / 25.0
    assert steps == pytest.approx((h_acc - max(law_h, RAMP_MIN_HEADWAY)) / (ctl.fallback.rejoin_rate * dt), abs=2)


def test_degraded_platoon_opens_to_the_acc_gap_without_braking_hard():
    """Every beacon lost: each follower opens its gap from 5 m to ACC's 2 + 0.8 v.

    Vehicle 1 (a constant-speed leader ahead) brakes at most lambda rho v (docs eq. D3:
    0.1 * 0.1 * 27.8 = 0.28 m/s^2) plus the tight loop's overshoot (measured 0.39); the
    others add their predecessors' deceleration: the degraded platoon is not string stable
    (measured 0.39 ... 4.5 m/s^2 along 7 followers: docs, benchmarks/README.md)."""
    model, result = _run(ALL_LOST)
    gaps = _gaps(result)
    v = result.states[-1, 0, 1:, 1]
    np.testing.assert_allclose(gaps[-1], STANDSTILL + 0.8 * v, atol=0.2)
    assert gaps.min() >= 5.0 - 1e-9  # opening only
    decel = -result.states[:, 0, 1:, 2].min(axis=0)
    bound = 0.1 * 0.1 * 27.7778
    assert decel[0] <= 1.5 * bound
    assert decel.max() < 9.0  # never the full brake
    assert np.all(np.diff(decel) > 0)  # each follower brakes more than the one ahead (no string stability)


def test_rejoin_closes_the_gap_back_to_cacc_more_gently_than_the_acc_fallback():
    """Every beacon lost until t = 20 s (a burst attack at 100 % loss), then delivered: back
    at CACC's 5 m without a collision, each follower accelerating less than with the plain
    "acc" fallback (measured: 0.17 ... 1.14 m/s^2 against 0.59 ... 1.52)."""
    sets = ["leader.t_brake=1000", "simulation.duration=120", 'network.loss={type="none"}',
            'attacks=[{type="burst", start=0.0, stop=20.0, low=1.0, high=1.0, hold=1.0}]']
    peak = {}
    for kind in ("acc-ramp", "acc"):
        _, result = _run(sets + [f'controller.fallback={{kind="{kind}", max_age=0.3}}'])
        gaps, t = _gaps(result), result.time
        assert gaps[t <= 20.0][-1].min() > 15.0  # opened while the beacons were lost
        np.testing.assert_allclose(gaps[-1], 5.0, atol=0.1)
        assert result.min_gap.min() > 4.9
        peak[kind] = result.states[t > 20.0, 0, 1:, 2].max(axis=0)
    assert np.all(peak["acc-ramp"] < peak["acc"])


def test_acc_ramp_is_the_same_on_both_engines():
    _, a = _run(["simulation.duration=30"], runs=3, engine="numpy")
    _, b = _run(["simulation.duration=30"], runs=3, engine="compiled")
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-12)


def test_degradation_braking_20_seeds_no_collision_where_acc_fallback_collides():
    """benchmarks/safety.py runs 100 (0 collision runs; cacc-braking-lossy 91)."""
    _, ramp = _run([], runs=20)
    loaded = load("cacc-braking-lossy", [])
    plain = simulate(build_model(loaded), run_keys(loaded.scenario.seed, 20))
    assert len({e.run for e in plain.collisions}) >= 10
    assert not ramp.collisions and ramp.min_gap.min() > 0.0
