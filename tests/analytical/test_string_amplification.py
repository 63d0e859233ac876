"""String amplification: n/a below the floor, the closed form where errors are above it."""

import numpy as np
import pytest

from platoonlab.analysis.metrics import STRING_AMPLIFICATION_FLOOR, compute_metrics
from platoonlab.scenario.build import build_model
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.load import load
from tests.helpers import run, scenario

T, TAU, GAINS = 0.5, 0.15, (1.0, 2.0, 0.5)


def predecessor_transfer(w, tau):
    """P-F linear consensus: E_i(s) / E_{i-1}(s) = p e^{-s tau} / (s^2 (T s + 1) + p e^{-s tau})."""
    rho, beta, gamma = GAINS
    s = 1j * w
    p = rho + beta * s + gamma * s * s
    return p * np.exp(-s * tau) / (s * s * (T * s + 1) + p * np.exp(-s * tau))


def test_the_string_stable_seed_platoon_has_no_amplification_above_one():
    # lpf-trapezoid: follower 1 takes the manoeuvre (~0.9 m), the others keep errors of ~1 mm,
    # whose ratios (up to 1.8) used to be reported; now they are n/a.
    loaded = load("lpf-trapezoid", ["simulation.duration=60"])
    res = simulate(build_model(loaded), run_keys(loaded.scenario.seed, 1))
    m = compute_metrics(res)
    v = m["vehicles"]
    peaks = [x["spacing_error_max"] for x in v]
    assert peaks[0] > 0.5 and max(peaks[1:]) < STRING_AMPLIFICATION_FLOOR  # the premise
    assert v[0]["string_amplification"] is None  # no predecessor error
    assert v[1]["string_amplification"] == pytest.approx(peaks[1] / peaks[0]) and v[1]["string_amplification"] < 0.01
    assert all(x["string_amplification"] is None for x in v[2:])
    assert m["overall"]["string_amplification"] < 1.0
    assert m["string_amplification_floor"] == STRING_AMPLIFICATION_FLOOR == 0.01


def test_a_string_unstable_platoon_matches_the_transfer_at_the_excitation_frequency():
    # P-F, gains (1, 2, 0.5), constant 0.15 s delay: |G| peaks at 1.489. A small sinusoidal
    # leader at the peak frequency: every ratio of peak errors is |G(j w0)| with the delay
    # tau + dt/2 (the zero-order hold adds half a step), from errors well above the floor.
    w = np.linspace(0.05, 5.0, 20001)
    w0 = w[np.abs(predecessor_transfer(w, TAU)).argmax()]
    dt = 0.01
    data = scenario(**{"topology": {"type": "pf"}, "simulation.duration": 80.0, "simulation.dt": dt,
                       "platoon.followers": 4,
                       "leader": {"type": "sinusoid", "mean": 20.0, "amplitude": 0.1,
                                  "frequency": w0 / (2 * np.pi), "command": "track-speed"},
                       "network": {"type": "prescribed", "delay": {"type": "constant", "value": TAU}},
                       "controller": {"type": "linear-consensus", "gains": list(GAINS)}})
    m = compute_metrics(run(data))
    v = m["vehicles"]
    expected = abs(predecessor_transfer(w0, TAU + dt / 2))
    assert expected > 1.49
    for i in (1, 2, 3):
        assert v[i - 1]["spacing_error_max"] > 10 * STRING_AMPLIFICATION_FLOOR
        assert v[i]["string_amplification"] == pytest.approx(expected, rel=1e-4)
    assert m["overall"]["string_amplification"] == pytest.approx(expected, rel=1e-4)
