"""--set TABLE.type=NEW replaces the keys of the old type (issue 31): the new type's keys,
set before or after the type, are kept; the others dropped. Three component kinds, and a
junction scenario (another schema)."""

import pytest

from platoonlab.core.errors import InputError
from platoonlab.scenario.load import load


def _sets(*items):
    return list(items)


def test_a_constant_latency_becomes_uniform_with_its_low_and_high():
    loaded = load("deploy-lpf-loopback", _sets("network.latency.type=uniform", "network.latency.low=0.01",
                                         "network.latency.high=0.05"))
    latency = loaded.scenario.network.latency
    assert (latency.type, latency.low, latency.high) == ("uniform", 0.01, 0.05)


def test_a_uniform_latency_becomes_constant_and_a_key_set_before_the_type_survives():
    loaded = load("lpf-trapezoid", _sets("network.latency.value=0.02", "network.latency.type=constant"))
    latency = loaded.scenario.network.latency
    assert (latency.type, latency.value) == ("constant", 0.02)


def test_a_constant_prescribed_delay_becomes_a_sinusoid():
    loaded = load("cacc-sinusoid", _sets("network.delay.type=sinusoid", "network.delay.mean=0.1",
                                         "network.delay.amplitude=0.05"))
    delay = loaded.scenario.network.delay
    assert (delay.type, delay.mean, delay.amplitude) == ("sinusoid", 0.1, 0.05)


def test_a_trapezoid_leader_becomes_a_constant_speed_leader():
    loaded = load("lpf-trapezoid", _sets("leader.type=constant", "leader.speed=25"))
    assert loaded.scenario.leader.type == "constant" and loaded.scenario.leader.speed == 25


def test_no_loss_becomes_gilbert_elliott():
    loaded = load("lpf-trapezoid", _sets("network.loss.type=gilbert-elliott", "network.loss.p=0.05",
                                         "network.loss.r=0.25"))
    loss = loaded.scenario.network.loss
    assert (loss.type, loss.p, loss.r) == ("gilbert-elliott", 0.05, 0.25)


def test_a_junction_s_latency_changes_type_too():
    loaded = load("junction-seed-5g", _sets("network.latency.type=constant", "network.latency.value=0.03"))
    assert (loaded.scenario.network.latency.type, loaded.scenario.network.latency.value) == ("constant", 0.03)


def test_the_same_type_keeps_every_key_and_a_missing_key_is_still_reported():
    loaded = load("lpf-trapezoid", _sets("network.latency.type=uniform"))
    assert loaded.scenario.network.latency.low == 0.01 and loaded.scenario.network.latency.high == 0.05
    with pytest.raises(InputError, match="network.latency.value"):  # constant needs its value
        load("lpf-trapezoid", _sets("network.latency.type=constant"))


def test_an_unknown_type_drops_nothing_and_is_refused_by_the_schema():
    with pytest.raises(InputError, match="network.latency"):
        load("lpf-trapezoid", _sets("network.latency.type=gaussian"))
