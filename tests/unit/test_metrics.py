"""Metrics on hand-made trajectories with known answers."""

import numpy as np
import pytest

from platoonlab.analysis.metrics import compute_metrics
from platoonlab.core.collisions import CollisionEvent
from platoonlab.core.model import SimResult
from tests.helpers import model_of, scenario


def make_result(errors: np.ndarray, dt_rec: float = 1.0):
    """Followers placed so their spacing errors are ``errors`` (R, followers) at 20 m/s."""
    model = model_of(scenario())
    R, F = errors.shape
    states = np.zeros((R, 1, F + 1, 4))
    states[..., 1] = 20.0
    for i in range(1, F + 1):
        states[:, 0, i, 0] = states[:, 0, i - 1, 0] - 4.0 - 5.0 - errors[:, i - 1]
    states[..., 3] = 0.0
    time = np.arange(R) * dt_rec
    gaps = states[:, 0, :-1, 0] - 4.0 - states[:, 0, 1:, 0]
    return SimResult(time=time, states=states, age=np.zeros((R, 1, 5)), link_records={},
                     min_gap=gaps.min(axis=0)[None], model=model)


def test_rms_max_settling_and_string_amplification():
    e = np.array([[0.0, 0.0, 0.0],
                  [1.0, -2.0, 0.5],
                  [0.5, 1.0, 0.2],
                  [0.05, 0.0, 0.0],
                  [0.0, 0.0, 0.0]])
    m = compute_metrics(make_result(e), band=0.1)
    v1, v2, v3 = m["vehicles"]
    assert v1["spacing_error_max"] == pytest.approx(1.0)
    assert v1["spacing_error_rms"] == pytest.approx(np.sqrt((1 + 0.25 + 0.0025) / 5))
    assert v1["settling_time"] == pytest.approx(3.0)  # within 0.1 m from t = 3 s on
    assert v2["settling_time"] == pytest.approx(3.0)
    assert v3["settling_time"] == pytest.approx(3.0)
    assert v1["string_amplification"] is None
    assert v2["string_amplification"] == pytest.approx(2.0)
    assert v3["string_amplification"] == pytest.approx(0.25)
    assert m["overall"]["string_amplification"] == pytest.approx(2.0)
    assert m["overall"]["spacing_error_max"] == pytest.approx(2.0)
    assert v2["min_gap"] == pytest.approx(5.0 - 2.0)
    assert m["overall"]["collisions"] == 0


def test_a_platoon_still_outside_the_band_has_no_settling_time():
    e = np.array([[0.0], [0.5], [0.3]])
    m = compute_metrics(make_result(e[:, [0, 0, 0]]), band=0.1)
    assert m["overall"]["settling_time"] is None and m["vehicles"][0]["settling_time"] is None


def test_collisions_are_counted_per_vehicle():
    res = make_result(np.zeros((3, 3)))
    res.collisions = [CollisionEvent(0, 2, 1.0, -0.1), CollisionEvent(0, 2, 2.0, -0.2)]
    m = compute_metrics(res)
    assert [v["collisions"] for v in m["vehicles"]] == [0, 2, 0]
    assert m["overall"]["collisions"] == 2 and len(m["collision_events"]) == 2


def test_string_amplification_needs_a_predecessor_error_at_the_floor():
    # peaks 2 mm, 4 mm (below the 1 cm floor), then 1 cm (at it), 3 cm
    e = np.array([[0.0, 0.0, 0.0, 0.0], [0.002, -0.004, 0.01, 0.03], [0.0, 0.0, 0.0, 0.0]])
    res = make_result(e[:, :3])
    m = compute_metrics(res)
    assert [v["string_amplification"] for v in m["vehicles"]] == [None, None, None]
    assert m["overall"]["string_amplification"] is None
    m = compute_metrics(res, floor=0.001)
    assert [v["string_amplification"] for v in m["vehicles"]] == [None, pytest.approx(2.0), pytest.approx(2.5)]
    m = compute_metrics(make_result(e[:, 1:]))
    assert [v["string_amplification"] for v in m["vehicles"]] == [None, None, pytest.approx(3.0)]
