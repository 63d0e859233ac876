import numpy as np
import pytest

from platoonlab.core.errors import InputError
from platoonlab.vehicles.profiles import EmergencyBraking, Sinusoid, Trapezoid, read_speed_csv, wltc_class3b


def test_wltc_class3b_matches_the_gtr15_checksum_and_phase_lengths():
    full = wltc_class3b()
    assert full.speed.size == 1801
    # GTR No. 15 gives the sum of the 1 Hz speeds of class 3b: 83758.6 km/h.
    assert full.speed.sum() * 3.6 == pytest.approx(83758.6, abs=0.05)
    assert full.speed.max() * 3.6 == pytest.approx(131.3)
    low = wltc_class3b(["low"])
    assert low.speed.size == 590 and low.speed.max() * 3.6 == pytest.approx(56.5)
    assert wltc_class3b(["extra_high"]).speed.size == 323


def test_trapezoid_reference_is_consistent():
    p = Trapezoid(20, 30, 10, accel=1.0, decel=2.0, t_start=5, cruise_time=10)
    t = np.arange(0, 40, 0.01)
    v, a = p.reference(t)
    assert v[0] == 20 and v[-1] == 10 and v.max() == pytest.approx(30)
    # a is the derivative of v (the profile is piecewise linear).
    mismatch = np.abs(np.diff(v) / 0.01 - a[:-1]) > 1e-6
    assert mismatch.sum() <= 4  # only in the steps that straddle the four corners


def test_sinusoid_defaults_are_plexes():
    p = Sinusoid()
    v, _ = p.reference(np.arange(0, 5, 0.001))
    assert v.max() * 3.6 == pytest.approx(110, abs=1e-3) and v.min() * 3.6 == pytest.approx(90, abs=1e-3)


def test_emergency_braking_reaches_the_final_speed():
    v, a = EmergencyBraking(30, 10, 8).reference(np.arange(0, 20, 0.01))
    assert v[0] == 30 and v[-1] == 0 and a.min() == -8


def test_csv_trace(tmp_path):
    f = tmp_path / "v.csv"
    f.write_text("# a comment\ntime,speed\n0,10\n10,20\n")
    v, a = read_speed_csv(f).reference(np.array([0.0, 5.0, 10.0, 15.0]))
    assert v.tolist() == [10, 15, 20, 20] and a.tolist() == [1, 1, 0, 0]
    f.write_text("time,speed\n0,10\n0,20\n")
    with pytest.raises(InputError, match="time.*strictly increasing"):
        read_speed_csv(f)
