"""Each attack changes exactly what it claims, and nothing outside its schedule and targets."""

import numpy as np
import pytest

from tests.helpers import model_of, run, scenario
from tests.probe import ViewProbe

UNDELAYED = {"type": "prescribed", "delay": {"type": "constant", "value": 0.0}}
BEACONS = {"type": "beacon", "period": 0.1, "phase": "aligned",
           "latency": {"type": "constant", "value": 0.02}, "loss": {"type": "none"}}
START = 3.0


def probed(attacks, network=BEACONS, topology="br", duration=6.0, followers=4):
    data = scenario(**{"simulation.duration": duration, "network": network, "topology": {"type": topology},
                       "platoon.followers": followers, "attacks": attacks,
                       "leader": {"type": "sinusoid", "mean": 20.0, "amplitude": 2.0, "frequency": 0.3}})
    probe = ViewProbe(followers + 1)
    res = run(data, controller=probe)
    return res, probe, model_of(data).links


def views(probe):
    return np.array(probe.sender), np.array(probe.age)  # (K+1, F, B, E), (K+1, B, E)


@pytest.mark.parametrize("network", [BEACONS, UNDELAYED])
def test_falsification_shifts_only_the_targets_beacons_after_the_start(network):
    _, clean, links = probed([], network)
    _, hit, _ = probed([{"type": "falsification", "targets": [2], "start": START, "offset": 5.0}], network)
    (s0, a0), (s1, a1) = views(clean), views(hit)
    np.testing.assert_array_equal(a0, a1)  # the channel is untouched
    diff = s1 - s0
    t_gen = np.arange(diff.shape[0])[:, None] * 0.01 - a0[:, 0, :]  # generation time of each copy
    from_target = links.sender == 2
    attacked = (t_gen >= START - 1e-9) & from_target[None, :]
    np.testing.assert_allclose(diff[:, 0, 0][attacked], 5.0, atol=1e-9)  # position field
    assert np.all(diff[:, 0, 0][~attacked] == 0.0)
    assert np.all(diff[:, 1:] == 0.0)  # speed, acceleration, control untouched


def test_falsification_ramp_and_noise():
    _, clean, links = probed([])
    _, ramp, _ = probed([{"type": "falsification", "targets": [1], "start": START, "field": "speed", "ramp": 2.0}])
    (s0, a0), (s1, _) = views(clean), views(ramp)
    t_gen = np.arange(s0.shape[0])[:, None] * 0.01 - a0[:, 0, :]
    e = np.flatnonzero(links.sender == 1)[0]
    later = t_gen[:, e] >= START
    np.testing.assert_allclose((s1 - s0)[later, 1, 0, e], 2.0 * (t_gen[later, e] - START), atol=1e-9)
    _, noisy, _ = probed([{"type": "falsification", "targets": [1], "start": START, "noise_std": 0.5}])
    d = (views(noisy)[0] - s0)[:, 0, 0, e]
    assert 0.3 < np.std(d[later]) < 0.7 and np.all(d[~later] == 0.0)


def test_replay_sends_the_targets_old_state():
    res, hit, links = probed([{"type": "replay", "targets": [1], "start": START, "lag": 1.0}], UNDELAYED)
    sender = views(hit)[0]
    e = np.flatnonzero(links.sender == 1)[0]
    k = np.arange(sender.shape[0])
    later = k * 0.01 >= START
    np.testing.assert_array_equal(sender[later, 0, 0, e], res.position[k[later] - 100, 0, 1])
    np.testing.assert_array_equal(sender[~later, 0, 0, e], res.position[k[~later], 0, 1])


def test_dos_drops_beacons_to_the_target_only_at_the_rate_claimed():
    _, clean, links = probed([], duration=200.0)
    _, hit, _ = probed([{"type": "dos", "targets": [3], "start": START, "delivery": 0.7}], duration=200.0)
    (_, a0), (_, a1) = views(clean), views(hit)
    to_target = links.receiver == 3
    np.testing.assert_array_equal(a0[:, :, ~to_target], a1[:, :, ~to_target])
    before = np.arange(a0.shape[0]) * 0.01 < START
    np.testing.assert_array_equal(a0[before], a1[before])
    # Fresh beacons (age = latency right after an arrival) on target links, after the start.
    k0 = int(START / 0.01) + 2
    arrivals = np.sum(np.isclose(a1[k0:, 0, to_target], 0.02))
    nominal = np.sum(np.isclose(a0[k0:, 0, to_target], 0.02))
    assert abs(arrivals / nominal - 0.7) < 0.03  # 1970 beacons per link: sd of the rate ~0.01


def test_burst_loss_rate_stays_in_its_band_and_starts_on_time():
    _, hit, links = probed([{"type": "burst", "start": START, "low": 0.4, "high": 0.6, "hold": 10.0}],
                           duration=203.0)
    age = views(hit)[1][:, 0, :]
    k = np.arange(age.shape[0])
    fresh = np.isclose(age, 0.02) & ((k - 2) % 10 == 0)[:, None]  # arrivals of on-time beacons
    sent = ((k - 2) % 10 == 0)[:, None] & np.ones(age.shape, bool)
    for w in range(1, 20):  # each 10 s hold window after the start
        window = (k * 0.01 >= START + 10 * w) & (k * 0.01 < START + 10 * w + 10)
        rate = 1 - fresh[window].sum() / sent[window].sum()
        assert 0.35 < rate < 0.65, (w, rate)
    before = k * 0.01 < START
    assert fresh[before].sum() == sent[before & (k >= 2)].sum()


def test_delay_injection_adds_exactly_the_extra_delay_to_the_targets_links():
    _, clean, links = probed([])
    _, hit, _ = probed([{"type": "delay-injection", "targets": [2], "start": START, "extra": 0.05}])
    (_, a0), (_, a1) = views(clean), views(hit)
    to_target = links.receiver == 2
    np.testing.assert_array_equal(a0[:, :, ~to_target], a1[:, :, ~to_target])
    k0 = int((START + 0.2) / 0.01)
    # After the switch-over, right after each arrival the age is latency + extra.
    assert np.isclose(a1[k0:, 0, to_target].min(), 0.07) and np.isclose(a0[k0:, 0, to_target].min(), 0.02)


def test_spoofing_offsets_the_targets_acceleration_only():
    res, _, _ = probed([{"type": "spoofing", "targets": [2], "start": START, "offset": 3.5}], UNDELAYED)
    acc = res.acceleration[:, 0]
    t = res.time
    # The probe commands nothing: the target follows the offset through its 0.5 s lag.
    expected = np.where(t >= START, 3.5 * (1 - np.exp(-(t - START) / 0.5)), 0.0)
    np.testing.assert_allclose(acc[:, 2], expected, atol=1e-9)
    assert np.all(acc[:, [1, 3, 4]] == 0.0)
    assert np.all(res.control[:, 0, 2] == 0.0)  # its beacons still report what its controller commanded


def test_periodic_schedule_switches_on_and_off():
    res, _, _ = probed([{"type": "spoofing", "targets": "all", "start": 1.0, "period": 2.0, "duration": 0.5,
                         "offset": 1.0}], UNDELAYED)
    t = res.time
    on = (t >= 1.0) & (np.mod(t - 1.0, 2.0) < 0.5)
    jerk_on = np.diff(res.acceleration[:, 0, 1]) > 0
    assert np.array_equal(jerk_on, on[:-1])


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_a_delay_injection_adds_its_whole_steps_to_latencies_that_round_up(engine):
    # 0.045 s -> 5 steps and 0.025 s -> 3 steps: 8 steps in all, one more than
    # ceil((0.045 + 0.025) / dt) = 7 (the arrival plan once ran out of room here).
    data = scenario(**{"simulation.engine": engine, "network.latency": {"type": "constant", "value": 0.045},
                       "network.phase": "aligned", "simulation.duration": 4.0,
                       "attacks": [{"type": "delay-injection", "targets": [2], "start": 1.0, "extra": 0.025}]})
    res = run(data)
    links = model_of(data).links
    late = res.time >= 2.0
    to_target, others = links.receiver == 2, links.receiver != 2
    # Freshest information right after each arrival: 5 steps old, 8 steps to the target.
    assert res.age[late][:, 0, to_target].min() == pytest.approx(0.08)
    assert res.age[late][:, 0, others].min() == pytest.approx(0.05)


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_payload_attacks_act_in_every_run_with_a_constant_whole_step_delay(engine):
    # Several runs and a delay of whole steps (the history copy path): once the copies
    # were a strided gather and the attack corrupted a temporary instead of the view.
    attack = {"type": "falsification", "targets": [1], "start": 1.0, "offset": 5.0}
    clean = run(scenario(runs=2, network=UNDELAYED, **{"simulation.engine": engine}))
    hit = run(scenario(runs=2, network=UNDELAYED, attacks=[attack], **{"simulation.engine": engine}))
    assert hit.engine == engine
    for b in range(2):
        assert np.abs(hit.position[:, b] - clean.position[:, b]).max() > 0.1
