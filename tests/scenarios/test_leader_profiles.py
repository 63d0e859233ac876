"""Built-ins do what their description says: every platoon leader's profile asks for
accelerations within the leader's command limits (a scenario whose leader must saturate
says so in its description), and the fixed PLEXE sinusoid's leader follows 100 +- 10 km/h;
the report's verdict warns when a leader cannot follow its profile."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.kinds import kind_of
from platoonlab.report.verdict import leader_warnings, verdict
from platoonlab.run.pipeline import execute
from platoonlab.scenario.load import library_names, load

PLATOONS = [n for n in library_names() if kind_of(load(n).scenario).name == "platoon"]


@pytest.mark.parametrize("name", PLATOONS)
def test_every_builtin_leader_profile_is_within_its_command_limits(name):
    loaded = load(name)
    model = kind_of(loaded.scenario).build(loaded)
    lo, hi = model.vehicles.u_min[0], model.vehicles.u_max[0]
    a = model.leader_accel
    if "saturat" in (loaded.scenario.description or "").lower():
        return  # says so: the verdict's warning is then expected
    assert a.min() >= lo - 1e-9 and a.max() <= hi + 1e-9, (name, a.min(), a.max(), lo, hi)


def _leader_error(result, mean=27.7778, amplitude=2.7778, frequency=0.1) -> float:
    """max |v_0 - v_ref| over the run, v_ref written here from the description (100 +- 10 km/h)."""
    v_ref = mean + amplitude * np.sin(2 * np.pi * frequency * result.time)
    return float(np.abs(result.speed[:, 0, 0] - v_ref).max())


def test_the_plexe_sinusoid_leader_follows_100_plus_minus_10_kmh_and_the_old_one_is_warned_about():
    fixed = execute(load("cacc-sinusoid"))
    speed = fixed.result.result.speed[:, 0, 0]
    assert 24.5 < speed.min() < 25.3 and 30.3 < speed.max() < 31.1  # 100 +- 10 km/h = 25.0 .. 30.6 m/s
    # a speed loop lags a sinusoid: |e| = T w^2 / |k - T w^2 + j w| x amplitude = 0.54 m/s at 0.1 Hz
    assert _leader_error(fixed.result.result) < 0.6
    assert fixed.manifest["leader"]["speed_error_max"] == pytest.approx(_leader_error(fixed.result.result), abs=1e-9)
    assert leader_warnings(fixed.manifest["leader"]) == []

    # the built-in as it was: PLEXE's 0.2 Hz driven by its acceleration alone, clipped at 2.5 m/s^2
    old = execute(load("cacc-sinusoid", ["leader.frequency=0.2", "leader.command=acceleration"]))
    assert _leader_error(old.result.result, frequency=0.2) > 10  # drifted to ~10.7 m/s
    warnings = leader_warnings(old.manifest["leader"])
    assert len(warnings) == 2 and "beyond its command limits" in warnings[0] and "strays up to 17" in warnings[1]
    shown = verdict({"kind": "platoon", "runs": 1, "controller": "cacc", "topology": "lpf", **old.manifest},
                    old.metrics)
    assert shown.warnings[:2] == tuple(warnings)
