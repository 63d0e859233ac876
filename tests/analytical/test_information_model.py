"""The information model: prescribed delays are exact shifts, beacon ages are exact."""

import numpy as np
import pytest

from tests.helpers import model_of, run, scenario
from tests.probe import ViewProbe

SINE_LEADER = {"type": "sinusoid", "mean": 20.0, "amplitude": 3.0, "frequency": 0.2}


@pytest.mark.parametrize("tau", [0.0, 0.05, 0.3, 1.0])
def test_constant_prescribed_delay_is_an_exact_time_shift(tau):
    data = scenario(**{"leader": SINE_LEADER, "network": {"type": "prescribed", "delay": {"type": "constant", "value": tau}},
                       "simulation.duration": 5.0, "topology": {"type": "br"}})
    probe = ViewProbe(4)
    res = run(data, controller=probe)
    links = model_of(data).links
    shift = int(round(tau / 0.01))
    sender = np.array(probe.sender)  # (K+1, F, B, E)
    own = np.array(probe.own)
    fields = [res.position, res.speed, res.acceleration]
    for f, rec in enumerate(fields):
        for e in range(links.size):
            j, i = links.sender[e], links.receiver[e]
            # After the delay has elapsed the view is the recorded trajectory, shifted.
            np.testing.assert_array_equal(sender[shift:, f, 0, e], rec[: rec.shape[0] - shift, 0, j])
            np.testing.assert_array_equal(own[shift:, f, 0, e], rec[: rec.shape[0] - shift, 0, i])
            # Before it, the constant initial function.
            np.testing.assert_array_equal(sender[:shift, f, 0, e], rec[0, 0, j])
    np.testing.assert_allclose(np.array(probe.age), tau)


def test_time_varying_prescribed_delay_interpolates_the_history():
    data = scenario(**{"leader": SINE_LEADER, "simulation.duration": 8.0,
                       "network": {"type": "prescribed", "delay": {"type": "sinusoid", "mean": 0.2, "amplitude": 0.15}}})
    probe = ViewProbe(4)
    res = run(data, controller=probe)
    time = res.time
    tau = 0.2 + 0.15 * np.sin(time)
    pos0 = res.position[:, 0, 0]
    expected = np.interp(time - tau, time, pos0)
    got = np.array(probe.sender)[:, 0, 0, 0]  # position on link 0 is 1 <- 0 under L-P-F
    assert model_of(data).links.sender[0] == 0
    later = time > 0.4
    # Linear interpolation of a smooth trajectory: error below v'' dt^2 / 8 ~ 1e-5 m here.
    np.testing.assert_allclose(got[later], expected[later], atol=2e-5)
    np.testing.assert_allclose(np.array(probe.age)[:, 0, 0], tau, atol=1e-12)


@pytest.mark.parametrize("latency,period", [(0.0, 0.01), (0.03, 0.1), (0.1, 0.1), (0.25, 0.2)])
def test_beacon_information_age_is_a_sawtooth_from_latency_to_latency_plus_period(latency, period):
    data = scenario(**{"simulation.duration": 3.0, "network.period": period, "network.phase": "aligned",
                       "network.latency": {"type": "constant", "value": latency}})
    probe = ViewProbe(4)
    res = run(data, controller=probe)
    age = np.array(probe.age)[:, 0, :]  # (K+1, E)
    k = np.arange(age.shape[0])
    steps_l, steps_p = int(round(latency / 0.01)), int(round(period / 0.01))
    # Freshest delivered beacon at step k: generated at the last multiple of the period <= k - L.
    gen = np.where(k >= steps_l, ((k - steps_l) // steps_p) * steps_p, 0)
    np.testing.assert_allclose(age, ((k - gen) * 0.01)[:, None] * np.ones(age.shape[1]), atol=1e-12)
    # The payload is the sender's state at generation time.
    sender = np.array(probe.sender)[:, 0, 0, :]
    links = model_of(data).links
    for e in range(links.size):
        np.testing.assert_array_equal(sender[:, e], res.position[gen, 0, links.sender[e]])


def test_a_fresher_beacon_is_never_replaced_by_an_older_one_arriving_late():
    # Latencies up to 0.35 s with 0.1 s beacons: beacons overtake each other.
    data = scenario(**{"simulation.duration": 20.0, "network.latency": {"type": "uniform", "low": 0.0, "high": 0.35}})
    probe = ViewProbe(4)
    run(data, controller=probe)
    age = np.array(probe.age)[:, 0, :]
    # Age grows by exactly dt per step, or does not grow (a fresher beacon arrived): never more.
    steps = np.diff(age, axis=0)
    assert np.all((np.abs(steps - 0.01) < 1e-9) | (steps <= 1e-12))
    assert age.max() <= 0.35 + 0.1 + 1e-9


def test_a_beacon_carries_the_command_applied_over_the_step_before_it():
    # The leader is driven (and disturbed): its command is non-zero and u + T w differs from u.
    data = scenario(**{"leader": SINE_LEADER, "simulation.duration": 3.0, "network.phase": "aligned",
                       "network.latency": {"type": "constant", "value": 0.05},
                       "disturbances": [{"type": "sinusoid", "vehicles": [0], "amplitude": 2.0}]})
    probe = ViewProbe(4)
    res = run(data, controller=probe)
    control = np.array(probe.sender)[:, 3, 0, 0]  # link 0 is 1 <- 0
    k = np.arange(control.size)
    gen = np.where(k >= 5, ((k - 5) // 10) * 10, 0)
    later = gen >= 10
    np.testing.assert_array_equal(control[later], res.control[gen[later] - 1, 0, 0])
    assert np.abs(res.control[:, 0, 0]).max() > 0.1
