"""Steady states of the spacing policies, heterogeneous platoons, collision events, traces."""

import numpy as np
import pytest

from tests.helpers import model_of, run, scenario
from tests.probe import ViewProbe

PRESCRIBED_ZERO = {"type": "prescribed", "delay": {"type": "constant", "value": 0.0}}


@pytest.mark.parametrize("topology", ["lpf", "pf", "blf", "br"])
def test_constant_headway_steady_state_gap_is_s0_plus_h_v(topology):
    data = scenario(**{"spacing": {"type": "constant-headway", "standstill": 2.0, "headway": 0.6},
                       "topology": {"type": topology}, "simulation.duration": 80.0,
                       "platoon.initial": {"position_error": [2.0, -1.0, 1.0]},
                       "network": PRESCRIBED_ZERO,
                       "controller": {"type": "linear-consensus", "gains": [1.0, 2.0, 0.5]}})
    res = run(data)
    # Leader at 20 m/s: every gap tends to 2 + 0.6 * 20 = 14 m.
    np.testing.assert_allclose(res.gap[-1, 0], 14.0, atol=1e-5)
    np.testing.assert_allclose(res.speed[-1, 0], 20.0, atol=1e-6)


def test_heterogeneous_lags_and_lengths_still_reach_the_formation():
    data = scenario(**{"platoon.lag": [0.3, 0.5, 0.8, 0.4], "platoon.length": [4.0, 12.0, 4.5, 6.0],
                       "platoon.initial": {"position_error": [1.0, 0.0, -1.0]}, "simulation.duration": 90.0})
    res = run(data)
    np.testing.assert_allclose(res.gap[-1, 0], 5.0, atol=1e-4)
    # The gap is measured from the predecessor's rear bumper, so lengths matter:
    pos = res.position[-1, 0]
    np.testing.assert_allclose(pos[:-1] - pos[1:], np.array([4.0, 12.0, 4.5]) + 5.0, atol=1e-4)


def test_a_collision_is_detected_and_reported_with_run_vehicle_and_time():
    # The leader brakes at 8 m/s^2 from 20 m/s; the followers can only brake at 2 m/s^2.
    data = scenario(**{"leader": {"type": "emergency-braking", "speed": 20.0, "t_brake": 2.0, "decel": 8.0},
                       "platoon.u_min": [-9.0, -2.0, -2.0, -2.0], "simulation.duration": 15.0})
    res = run(data)
    assert res.collisions, "the weak-braking follower must hit the leader"
    first = res.collisions[0]
    assert first.run == 0 and first.vehicle == 1 and first.time > 2.0 and first.gap <= 0.0
    assert res.min_gap[0, 0] < 0
    # Exact to the step: the first recorded instant (every step is recorded) with gap <= 0.
    gap = res.gap[:, 0, 0]
    first_contact = np.flatnonzero(gap <= 0)[0]
    assert first.time == pytest.approx(res.time[first_contact]) and first.gap == gap[first_contact]
    assert first_contact > 256  # past the monitor's first block of steps
    assert res.min_gap[0, 0] == gap.min()
    # One event per collision onset, not one per step in contact.
    assert len({(ev.run, ev.vehicle) for ev in res.collisions}) == len(res.collisions)


def test_latency_trace_sets_the_delay_of_each_beacon(tmp_path):
    (tmp_path / "lat.csv").write_text("time,latency\n0,0.02\n1.5,0.02\n1.51,0.07\n10,0.07\n")
    data = scenario(**{"simulation.duration": 3.0, "network.period": 0.1, "network.phase": "aligned",
                       "network.latency": {"type": "trace", "file": "lat.csv"}})
    probe = ViewProbe(4)
    run(data, base_dir=tmp_path, controller=probe)
    age = np.array(probe.age)[:, 0, 0]
    time = np.arange(age.size) * 0.01
    # Right after an arrival the age equals that beacon's latency: 0.02 s early, 0.07 s late.
    drops = np.flatnonzero(np.diff(age) < 0) + 1
    early = age[drops][time[drops] < 1.4]
    late = age[drops][time[drops] > 1.7]
    np.testing.assert_allclose(early, 0.02, atol=1e-12)
    np.testing.assert_allclose(late, 0.07, atol=1e-12)


def test_a_latency_trace_on_one_link_beside_random_latencies(tmp_path):
    (tmp_path / "lat.csv").write_text("time,latency\n0,0.08\n100,0.08\n")
    data = scenario(**{"simulation.duration": 3.0, "network.period": 0.1, "network.phase": "aligned",
                       "network.latency": {"type": "uniform", "low": 0.0, "high": 0.03},
                       "network.links": [{"receiver": 2, "sender": 1,
                                          "latency": {"type": "trace", "file": "lat.csv"}}]})
    probe = ViewProbe(4)
    res = run(data, base_dir=tmp_path, controller=probe)
    links = model_of(data, tmp_path).links
    traced = links.index(2, 1)
    age = np.array(probe.age)[:, 0, :]
    drops = np.flatnonzero(np.diff(age[:, traced]) < 0) + 1
    np.testing.assert_allclose(age[drops, traced], 0.08, atol=1e-12)
    others = np.delete(age, traced, axis=1)
    assert others.max() <= 0.03 + 0.1 + 1e-9 and res.time.size == age.shape[0]


def test_disturbance_trace_and_step_add_to_the_jerk(tmp_path):
    (tmp_path / "w.csv").write_text("time,value\n0,0\n2,1\n")  # a ramp w = t/2 on vehicle 1
    data = scenario(**{"simulation.duration": 3.0, "network": PRESCRIBED_ZERO,
                       "controller": {"type": "linear-consensus", "gains": [0.0, 0.0, 0.0]},
                       "disturbances": [{"type": "trace", "vehicles": [1], "file": "w.csv"},
                                        {"type": "step", "vehicles": [2], "value": 0.5, "t_start": 1.0},
                                        {"type": "constant", "vehicles": [3], "value": -0.2}]})
    res = run(data, base_dir=tmp_path)
    acc = res.acceleration[:, 0]
    t = res.time
    # With zero gains: a_2' = -a_2/T + 0.5 from t = 1 s, so a_2(t) = 0.5 T (1 - exp(-(t-1)/T)).
    expected = np.where(t >= 1.0, 0.5 * 0.5 * (1 - np.exp(-(t - 1.0) / 0.5)), 0.0)
    np.testing.assert_allclose(acc[:, 2], expected, atol=1e-12)
    np.testing.assert_allclose(acc[:, 3], -0.2 * 0.5 * (1 - np.exp(-t / 0.5)), atol=1e-12)
    # The ramp is held over each step (ZOH of w), so a_1 lags the continuous solution
    # a(t) = (T/2)(t - T(1 - exp(-t/T))) by at most w' T dt = 0.5 * 0.5 * 0.01.
    ramp = t <= 2.0
    exact = 0.25 * (t - 0.5 * (1 - np.exp(-t / 0.5)))
    np.testing.assert_allclose(acc[ramp, 1], exact[ramp], atol=0.5 * 0.5 * 0.01)
    assert np.abs(acc[ramp, 1] - exact[ramp]).max() > 1e-4  # ... and it is the held, not the exact, input
