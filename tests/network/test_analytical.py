"""The 802.11p analytical level: PDR(d) is the closed form of Nakagami-m fading over the
path-loss law, an isolated link delivers that fraction of its beacons, and both engines
make the same decisions from the same numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platoonlab.core.rng import run_keys
from platoonlab.network.radio.analytical import pdr_table
from platoonlab.network.radio.params import Radio80211p
from tests.engine.agreement import assert_engines_agree, both_engines
from tests.helpers import model_of, run, scenario

C = 299_792_458.0


def friis_dbm(d, tx_dbm=20.0, f_hz=5.89e9, alpha=2.0):
    """Free-space mean received power written out here: P_t (c / f)^2 / (16 pi^2 d^alpha)."""
    lam = C / f_hz
    return tx_dbm + 10 * math.log10(lam**2 / (16 * math.pi**2)) - 10 * alpha * math.log10(d)


def erlang_survival(m: int, x: float) -> float:
    """Q(m, x) for integer m: exp(-x) sum_{k<m} x^k / k! (no scipy)."""
    return math.exp(-x) * sum(x**k / math.factorial(k) for k in range(m))


# Distances on and off the table's nodes, from a few metres to beyond the range (the table bridges
# a band edge of m linearly over one 0.25 m step: 79.75-80 m here, so 79.7 and 80.3).
DISTANCES = [3.0, 47.3, 79.7, 80.3, 212.77, 640.05, 1111.1, 1820.4, 2500.3, 3999.9, 7000.2]


@pytest.mark.parametrize("m, alpha, tx, sens", [(1, 2.0, 20.0, -94.0), (3, 2.0, 20.0, -94.0),
                                                (2, 2.4, 23.0, -90.0), (1, 3.0, 20.0, -85.0)])
def test_pdr_is_the_erlang_closed_form(m, alpha, tx, sens):
    """Integer m: PDR(d) = Q(m, m T / Pbar(d)), T = max(sensitivity, noise + SNR threshold)."""
    radio = Radio80211p(m_from=(0.0,), m_bands=(float(m),), alpha=alpha, tx_power_dbm=tx, sensitivity_dbm=sens)
    threshold_dbm = max(sens, -97.0 + 4.0)
    table = pdr_table(radio)
    for d in DISTANCES:
        ratio = 10 ** ((threshold_dbm - friis_dbm(d, tx, alpha=alpha)) / 10)
        assert table.at(np.array([d]))[0] == pytest.approx(erlang_survival(m, m * ratio), abs=2e-5), d


def test_pdr_bands_switch_m_at_80_m():
    """PLEXE's bands: m = 1.5 below 80 m, 0.75 beyond (Q from scipy for non-integer m)."""
    from scipy.special import gammaincc

    radio = Radio80211p()  # defaults: 20 dBm, free space, sensitivity -94, noise -97, 4 dB
    table = pdr_table(radio)
    for d in DISTANCES:
        m = 1.5 if d < 80 else 0.75
        ratio = 10 ** ((-93.0 - friis_dbm(d)) / 10)
        assert table.at(np.array([d]))[0] == pytest.approx(gammaincc(m, m * ratio), abs=2e-5), d
    assert table.at(np.array([1e6, np.nan]))[0] == 0.0


def test_no_fading_is_a_disc():
    radio = Radio80211p(m_from=(), m_bands=())
    edge = 10 ** ((20.0 + 10 * math.log10((C / 5.89e9) ** 2 / (16 * math.pi**2)) + 93.0) / 20)  # Pbar(edge) = T
    pdr = pdr_table(radio).at(np.array([edge - 1.0, edge + 1.0]))
    assert pdr.tolist() == [1.0, 0.0]


def isolated_link(distance: float, runs: int, engine: str = "compiled") -> dict:
    """Leader and one follower at a constant distance (front bumpers) for 100 s of 10 Hz beacons."""
    return scenario(**{
        "runs": runs, "simulation": {"dt": 0.01, "duration": 100.0, "engine": engine},
        "platoon": {"followers": 1, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
        "spacing": {"type": "constant-distance", "distance": distance - 4.0},
        "network": {"type": "beacon", "period": 0.1, "channel": {"type": "80211p"}}})


@pytest.mark.parametrize("distance", [150.0, 1500.0, 2100.0, 2700.0])
def test_isolated_link_delivers_the_closed_form_fraction(distance):
    from scipy.special import gammaincc

    result = run(isolated_link(distance, runs=6))
    stats = result.radio
    assert stats.distance_sum[0] / stats.sent[0] == pytest.approx(distance, abs=1e-6)
    n = stats.sent[0]
    assert n == 6 * 1001
    expected = gammaincc(0.75, 0.75 * 10 ** ((-93.0 - friis_dbm(distance)) / 10))
    sigma = math.sqrt(expected * (1 - expected) / n) + 1e-9
    assert abs(stats.delivered[0] / n - expected) < 4.5 * sigma, (stats.delivered[0] / n, expected)


def test_engines_agree_on_80211p_beacons_with_attacks():
    """Distances that change (a trapezoid leader, long gaps so PDR varies), a DoS and a
    falsification on top: the same states, ages and channel counts in both engines."""
    data = scenario(**{
        "runs": 3, "simulation": {"dt": 0.01, "duration": 40.0},
        "platoon": {"followers": 4, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
        "leader": {"type": "trapezoid", "v_initial": 20.0, "v_cruise": 30.0, "v_final": 20.0, "accel": 1.0,
                   "decel": 1.0, "t_start": 5.0, "cruise_time": 10.0},
        "spacing": {"type": "constant-headway", "standstill": 300.0, "headway": 20.0},
        "network": {"type": "beacon", "period": 0.1, "channel": {"type": "80211p", "beacon_bytes": 300}},
        "attacks": [{"type": "dos", "targets": [2], "delivery": 0.7, "start": 10.0, "stop": 30.0},
                    {"type": "falsification", "targets": [1], "offset": 5.0, "noise_std": 0.5, "start": 20.0}]})
    model = model_of(data)
    fast, reference = both_engines(model, run_keys(3, 3))
    assert_engines_agree(fast, reference)
    a, b = fast.radio, reference.radio
    np.testing.assert_array_equal(a.sent, b.sent)
    np.testing.assert_array_equal(a.delivered, b.delivered)
    np.testing.assert_array_equal(a.distance_sum, b.distance_sum)
    np.testing.assert_array_equal(a.latency_hist, b.latency_hist)
    pdr = a.delivered / a.sent
    assert pdr.min() < 0.5 < pdr.max()  # the case exercises delivery and loss


def test_channel_replaces_latency_and_loss():
    from platoonlab.core.errors import InputError

    data = scenario(**{"network.channel": {"type": "80211p"}})  # BASE gives a latency
    with pytest.raises(InputError, match="network: .*remove latency$"):
        model_of(data)
