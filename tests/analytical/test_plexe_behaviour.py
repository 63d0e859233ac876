"""Known behaviour of the PLEXE controllers (Rajamani; Ploeg et al.; PLEXE's documentation)."""

import numpy as np
import pytest

from platoonlab.control.conformance import check_controller
from tests.helpers import model_of, run

UNDELAYED = {"type": "prescribed", "delay": {"type": "constant", "value": 0.0}}


def plexe(controller: dict, leader: dict, duration: float = 60.0, followers: int = 5, **extra) -> dict:
    data = {
        "schema_version": 1, "name": "plexe",
        "simulation": {"dt": 0.01, "duration": duration, "integrator": "plexe-euler"},
        "platoon": {"followers": followers, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
        "leader": leader, "topology": {"type": "lpf"}, "network": UNDELAYED,
        "controller": {"cc_desired_speed": 100.0, **controller},
    }
    data.update(extra)
    return data


@pytest.mark.parametrize("speed", [5.0, 20.0, 36.0])
def test_cacc_keeps_its_constant_spacing_at_any_constant_speed(speed):
    data = plexe({"type": "cacc"}, {"type": "constant", "speed": speed, "command": "acceleration"},
                 platoon={"followers": 5, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5,
                          "initial": {"position_error": [1.0, -1.0, 0.5, 0.0, -0.5]}})
    res = run(data)
    np.testing.assert_allclose(res.gap[-1, 0], 5.0, atol=1e-3)


@pytest.mark.parametrize("h", [0.3, 0.5, 1.0])
def test_ploeg_steady_gap_is_2_m_plus_h_v(h):
    speed = 25.0
    data = plexe({"type": "ploeg", "ploeg_h": h}, {"type": "constant", "speed": speed, "command": "acceleration"},
                 duration=90.0, platoon={"followers": 3, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5,
                                         "initial": {"position_error": [2.0, -1.0, 1.0]}})
    res = run(data)
    np.testing.assert_allclose(res.gap[-1, 0], 2.0 + h * speed, atol=1e-3)


def amplification(data):
    res = run(data)
    e = np.abs(res.spacing_error[res.time > 20.0, 0])  # after the start-up transient
    peaks = e.max(axis=0)
    return peaks[1:] / peaks[:-1]


SINE = {"type": "sinusoid", "command": "acceleration", "mean": 27.78, "amplitude": 2.78, "frequency": 0.2}


@pytest.mark.parametrize("controller", [{"type": "cacc"}, {"type": "ploeg"}])
def test_cacc_and_ploeg_are_string_stable_under_a_sinusoidal_leader(controller):
    ratios = amplification(plexe(controller, SINE))
    assert np.all(ratios <= 1.0 + 1e-6), ratios


def test_acc_with_a_short_headway_amplifies_errors_along_the_platoon():
    ratios = amplification(plexe({"type": "acc", "acc_headway": 0.3}, SINE))
    assert ratios.max() > 1.05, ratios  # the platoon's string amplification ratio
    # ... while a long headway does not (Rajamani: h large enough makes ACC string stable).
    assert np.all(amplification(plexe({"type": "acc", "acc_headway": 2.0}, SINE)) <= 1.0 + 1e-6)


@pytest.mark.parametrize("kind", ["acc", "cacc", "ploeg", "flatbed", "consensus"])
@pytest.mark.parametrize("topology", ["lpf", "br"])
def test_every_plexe_controller_conforms(kind, topology):
    data = plexe({"type": kind}, SINE, topology={"type": topology})
    model = model_of(data)
    check_controller(model.controller, model.links)


def test_consensus_runs_on_any_topology_and_reaches_its_steady_gap():
    for topology in ("pf", "blf"):
        data = plexe({"type": "consensus"}, {"type": "constant", "speed": 20.0, "command": "acceleration"},
                     duration=200.0, topology={"type": topology},
                     platoon={"followers": 4, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5,
                              "initial": {"position_error": [1.0, -1.0, 0.5, 0.0]}})
        res = run(data)
        np.testing.assert_allclose(res.gap[-1, 0], 15.0 + 0.8 * 20.0, atol=1e-2)


def test_cacc_falls_back_to_acc_when_beacons_stop():
    # Every beacon lost from t = 0 (loss 1): with the fallback, CACC drives on the radar.
    network = {"type": "beacon", "period": 0.1, "latency": {"type": "constant", "value": 0.0},
               "loss": {"type": "bernoulli", "p": 1.0}}
    leader = {"type": "emergency-braking", "speed": 25.0, "t_brake": 10.0, "decel": 2.0, "command": "acceleration"}
    hold = run(plexe({"type": "cacc", "fallback": {"kind": "hold", "max_age": 0.5}}, leader, duration=30.0,
                     network=network))
    acc = run(plexe({"type": "cacc", "acc_headway": 0.5, "fallback": {"kind": "acc", "max_age": 0.5}}, leader,
                    duration=30.0, network=network))
    stale = run(plexe({"type": "cacc"}, leader, duration=30.0, network=network))
    # Without fresh information, CACC on the t = 0 beacons and "hold" both crash into the
    # braking leader; the ACC fallback brakes on the radar and does not.
    assert not acc.collisions and acc.min_gap.min() > 0
    assert stale.collisions and hold.collisions


def test_radar_noise_perturbs_only_radar_controllers_and_is_reproducible():
    noisy = plexe({"type": "acc"}, SINE, duration=10.0, sensors={"radar_gap_std": 0.5, "radar_speed_std": 0.1})
    clean = run(plexe({"type": "acc"}, SINE, duration=10.0))
    first, second = run(noisy), run(noisy)
    np.testing.assert_array_equal(first.position, second.position)  # same seed, same noise
    assert np.abs(first.position - clean.position).max() > 1e-3
    np.testing.assert_array_equal(first.position[:, :, 0], clean.position[:, :, 0])  # the leader has no radar
