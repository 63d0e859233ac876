"""The 802.11p frame level: with one frame on the air at a time an isolated link delivers
the closed-form fraction; simultaneous frames collide, carrier sense defers, and the
platoon loop runs it on the compiled engine, with the numpy engine's numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platoonlab.network.radio.analytical import pdr_exact
from platoonlab.network.radio.frame import Medium, line_experiment
from platoonlab.network.radio.params import Radio80211p
from platoonlab.network.radio.phy import airtime
from platoonlab.core.rng import run_keys
from tests.engine.agreement import assert_engines_agree, both_engines
from tests.helpers import model_of, run, scenario


def binomial_close(delivered: int, sent: int, p: float, k: float = 4.5) -> bool:
    return abs(delivered / sent - p) < k * math.sqrt(p * (1 - p) / sent) + 1e-9


@pytest.mark.parametrize("error_model, distance", [("threshold", 1800.0), ("nist", 700.0), ("nist", 2600.0)])
def test_isolated_pair_delivers_the_closed_form(error_model, distance):
    """Two stations, frames far apart in time: PDR = (A-1) or (A-2) in both directions."""
    radio = Radio80211p(level="frame", error_model=error_model)
    out = line_experiment(radio, 2, distance, 10.0, 151.0, seed=7, offsets=[0.0, 0.05])
    expected = float(pdr_exact(radio, np.array([distance]))[0])
    assert min(out["sent"][1, 0], out["sent"][0, 1]) >= 1490  # 10 Hz over 149 s
    for i, j in ((1, 0), (0, 1)):
        assert binomial_close(out["delivered"][i, j], out["sent"][i, j], expected), (out["delivered"][i, j], expected)


def flat(**kw) -> Radio80211p:
    return Radio80211p(level="frame", m_from=(), m_bands=(), **kw)  # no fading: deterministic powers


def three_in_a_line(radio, starts, size=236):
    """Stations at -d, 0, +d; 0 and 2 send at the given instants; who receives what."""
    medium = Medium(radio, 3, np.random.default_rng(0))
    xy = np.array([[-300.0, 0.0], [0.0, 0.0], [300.0, 0.0]])
    for s, t in zip((0, 2), starts):
        medium.submit(s, t, xy, size, tag=s)
    medium.run_until(1.0)
    return {(int(r), f.sender): (bool(o), float(t_rx - f.t_gen))
            for f, rs, ok, t_rx in medium.received for r, o, t_rx in zip(rs, ok, t_rx)}


def test_simultaneous_frames_collide_at_a_receiver_between_them():
    # At the middle SINR is 0 dB < 4 dB: it locks on neither; the senders transmit: nothing.
    assert three_in_a_line(flat(), (0.010, 0.010)) == {}
    # One beacon period apart, the same frames reach everyone.
    assert all(ok for ok, _ in three_in_a_line(flat(), (0.010, 0.110)).values())


def test_carrier_sense_defers_the_second_frame():
    """The second frame arrives while the first is on the air: it waits for the end, AIFS
    and its backoff, then both reach every station."""
    radio = flat()
    got = three_in_a_line(radio, (0.010, 0.0101))
    assert all(ok for ok, _ in got.values()) and len(got) == 4
    t_air = airtime(236)
    first = got[(1, 0)][1]
    second = got[(1, 2)][1]
    assert first == pytest.approx(radio.aifs + t_air + 300.0 / 299_792_458.0, abs=1e-9)
    wait = second - (0.010 + radio.aifs + t_air - 0.0101) - radio.aifs - t_air - 300.0 / 299_792_458.0
    slots = wait / radio.slot
    assert 0 <= round(slots) <= radio.cw_min and slots == pytest.approx(round(slots), abs=1e-6)


def test_a_hidden_station_collides_without_carrier_sense():
    """Stations out of each other's sensing range transmit over each other: the one in the
    middle, locked on the first frame, loses it to the second."""
    radio = flat(tx_power_dbm=-5.0)  # range ~ 100 m: 0 and 2 (600 m apart) cannot sense each other
    medium = Medium(radio, 3, np.random.default_rng(0))
    xy = np.array([[-60.0, 0.0], [0.0, 0.0], [60.0, 0.0]])
    medium.submit(0, 0.010, xy, 236, tag=0)
    medium.submit(2, 0.0101, xy, 236, tag=2)
    medium.run_until(1.0)
    got = {(int(r), f.sender): bool(o) for f, rs, ok, _ in medium.received for r, o in zip(rs, ok)}
    assert got == {(1, 0): False}


def test_platoon_frame_level_on_the_compiled_engine():
    """The loop's frame level: an isolated link delivers the closed form, on the compiled
    engine (docs/engine.md)."""
    distance = 1900.0
    data = scenario(**{
        "runs": 2, "simulation": {"dt": 0.01, "duration": 60.0},
        "platoon": {"followers": 1, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
        "spacing": {"type": "constant-distance", "distance": distance - 4.0},
        "network": {"type": "beacon", "period": 0.1, "channel": {"type": "80211p", "level": "frame"}}})
    result = run(data)
    assert result.engine == "compiled"
    stats = result.radio
    expected = float(pdr_exact(Radio80211p(), np.array([distance]))[0])
    assert stats.sent[0] == 2 * 601
    assert binomial_close(stats.delivered[0], stats.sent[0], expected)
    lat = stats.latency_samples[0]
    assert lat.size == stats.delivered[0]
    assert np.allclose(lat, Radio80211p().aifs + airtime(236) + distance / 299_792_458.0, atol=1e-9)
    late = result.age[result.time > 1.0]
    assert late.min() == pytest.approx(0.01)  # a delivered beacon is used one step after generation


def test_engines_agree_on_the_frame_level_with_contention_and_attacks():
    """Six vehicles far enough apart to lose beacons, a background station that contends
    and interferes, a noisy falsification (deliveries in link order) and the adaptive law
    (which reads the receiver's own copy): both engines call the one medium, so every
    state, age, count and latency sample is the same."""
    data = scenario(**{
        "runs": 2, "simulation": {"dt": 0.01, "duration": 20.0},
        "platoon": {"followers": 5, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
        "leader": {"type": "trapezoid", "v_initial": 20.0, "v_cruise": 30.0, "v_final": 20.0, "accel": 1.0,
                   "decel": 1.0, "t_start": 2.0, "cruise_time": 5.0},
        "spacing": {"type": "constant-headway", "standstill": 250.0, "headway": 15.0},
        "network": {"type": "beacon", "period": 0.1, "channel": {
            "type": "80211p", "level": "frame", "error_model": "nist",
            "background": [{"x": 300.0, "y": 10.0, "rate": 200.0, "size": 400}]}},
        "attacks": [{"type": "falsification", "targets": [1], "offset": 5.0, "noise_std": 0.5, "start": 5.0}]})
    model = model_of(data)
    fast, reference = both_engines(model, run_keys(3, 2))
    assert_engines_agree(fast, reference)
    np.testing.assert_array_equal(fast.states, reference.states)  # one medium: to the bit
    a, b = fast.radio, reference.radio
    assert a.level == b.level == "frame"
    for name in ("sent", "delivered", "distance_sum"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.busy_time == b.busy_time and a.observed_time == b.observed_time
    assert len(a.latency_samples) == len(b.latency_samples) == model.links.size
    for x, y in zip(a.latency_samples, b.latency_samples):
        np.testing.assert_array_equal(x, y)
    pdr = a.delivered / a.sent
    assert pdr.min() < 0.1 and pdr.max() > 0.7  # the case exercises delivery and loss
