"""core/jitable.py: a law written once runs as Python and compiled with the same numbers,
and the compiled draws advance numpy's own streams as numpy's methods do."""

from __future__ import annotations

import numpy as np

from platoonlab.core.jitable import below, compiled, jitable
from platoonlab.network.radio.frame import Medium
from platoonlab.network.radio.params import Background, Radio80211p


@jitable
def _draws(rng, bounds, out):
    """Integers below each bound, interleaved with uniforms and gammas (shape < 1 and > 1):
    the three kinds of draw the frame level makes, sharing one stream."""
    for i in range(bounds.size):
        out[i, 0] = below(rng, bounds[i])
        out[i, 1] = rng.random()
        out[i, 2] = rng.gamma(0.75, 2.0)
        out[i, 3] = rng.gamma(1.5, 0.5)


def test_compiled_draws_are_numpy_generators_draws():
    bounds = np.array([1, 2, 16, 7, 2**31 + 5, 3, 2**32 - 1, 100] * 500, np.int64)
    expected = np.empty((bounds.size, 4))
    rng = np.random.default_rng(11)
    for i, n in enumerate(bounds):  # numpy itself, one method call at a time
        expected[i] = rng.integers(0, n), rng.random(), rng.gamma(0.75, 2.0), rng.gamma(1.5, 0.5)
    for available in (True, False):
        out = np.empty_like(expected)
        rng = np.random.default_rng(11)
        compiled(_draws, available)(rng, bounds, out)
        assert np.array_equal(out, expected), available
    # The stream carries on where the compiled draws left it, its buffered 32-bit half included.
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    compiled(_draws)(rng_a, bounds[:3], np.empty((3, 4)))
    _draws(rng_b, bounds[:3], np.empty((3, 4)))
    assert rng_a.integers(0, 2**20) == rng_b.integers(0, 2**20) and rng_a.random() == rng_b.random()


def test_the_medium_as_python_and_compiled_decides_alike(monkeypatch):
    """The same frames through the uncompiled and the compiled medium: the same receptions."""
    import platoonlab.network.radio.frame as frame

    radio = Radio80211p(level="frame", error_model="nist", background=(Background(50.0, 5.0, 300.0, 400),))
    xy = np.column_stack([-250.0 * np.arange(6), np.zeros(6)])  # far enough to lose some
    xy = np.vstack([xy, [[50.0, 5.0]]])
    times = np.sort(np.random.default_rng(3).uniform(0.0, 0.05, 60))

    def receptions(available: bool):
        monkeypatch.setattr(frame, "compiled", lambda fn: compiled(fn, available))
        medium = Medium(radio, 7, np.random.default_rng(9), capacity=4)  # grows as it fills
        for i, t in enumerate(times):
            medium.submit(i % 7, t, xy, 236, tag=None if i % 7 == 6 else i)
        medium.run_until(1.0)
        return [(f, r.tolist(), ok.tolist(), t_rx.tolist()) for f, r, ok, t_rx in medium.received]

    python, fast = receptions(False), receptions(True)
    assert len(python) > 30 and any(not all(ok) for _, _, ok, _ in python)  # losses as well as receptions
    assert python == fast


def test_the_numpy_engine_runs_the_frame_level_as_python_with_the_compiled_numbers(monkeypatch):
    """Without Numba the numpy engine calls platoon_step as Python: the same run as the
    compiled engine's."""
    import platoonlab.network.radio.frame as frame
    from platoonlab.engine import compiled as compiled_engine
    from platoonlab.engine import simulate_numpy
    from platoonlab.core.rng import run_keys
    from tests.helpers import model_of, scenario

    data = scenario(**{
        "simulation": {"dt": 0.01, "duration": 3.0},
        "platoon": {"followers": 2, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
        "spacing": {"type": "constant-distance", "distance": 600.0},
        "network": {"type": "beacon", "period": 0.1,
                    "channel": {"type": "80211p", "level": "frame", "error_model": "nist"}}})
    model, keys = model_of(data), run_keys(4, 1)
    fast = compiled_engine.simulate(model, keys)
    monkeypatch.setattr(frame, "compiled", lambda fn: fn)  # what jitable.compiled gives without Numba
    python = simulate_numpy(model, keys)
    np.testing.assert_array_equal(fast.states, python.states)
    np.testing.assert_array_equal(fast.radio.delivered, python.radio.delivered)
    assert 0 < python.radio.delivered.sum() < python.radio.sent.sum()  # 600 m: some beacons lost
