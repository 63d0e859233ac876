"""The junction's stale-information guard (junction/guard.py, docs/junction.md)."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.junction.guard import GuardLinks, StaleGuard, guard_commands, least_advance, safe_age


def test_least_advance_is_the_full_brake_over_the_age():
    # 10 m/s, 6 m/s^2 over 1 s: 10 - 3 = 7 m; over 3 s it has stopped: 100 / 12
    assert least_advance(np.array(10.0), np.array(1.0), np.array(-6.0)) == pytest.approx(7.0)
    assert least_advance(np.array(10.0), np.array(3.0), np.array(-6.0)) == pytest.approx(100 / 12)
    assert least_advance(np.array(10.0), np.array(np.inf), np.array(-6.0)) == pytest.approx(100 / 12)


def test_least_advance_bounds_every_admissible_speed_profile():
    """Any trajectory with speed >= 0 and deceleration <= |a_min| advances at least d_min."""
    rng = np.random.default_rng(3)
    dt = 1e-3
    for _ in range(200):
        v0, age, b = rng.uniform(0, 15), rng.uniform(0.05, 4), rng.uniform(2, 8)
        accel = rng.uniform(-b, 3, size=int(age / dt))
        v = np.maximum(v0 + np.cumsum(accel) * dt, 0.0)
        v = np.minimum.accumulate(np.maximum(v, 0.0)) if rng.random() < 0.5 else v  # some only brake
        v = np.concatenate([[v0], v])
        dv = np.diff(v)
        assert np.all(dv >= -b * dt - 1e-12)
        travelled = np.sum(0.5 * (v[1:] + v[:-1])) * dt
        assert travelled >= least_advance(v0, dv.size * dt, -b) - 1e-9


def test_safe_age_fits_the_uncertainty_in_the_margin():
    tau = safe_age(4.0, np.array([-6.0]), np.array([3.0]))
    assert (3.0 + 6.0) * tau ** 2 / 2 == pytest.approx(4.0)


def _pair(x_i, v_i, x_j, v_j, age, rank_i=1, rank_j=0, conflict=True):
    """Vehicle 0 = i, vehicle 1 = j; the link i <- j is link 0, j <- i link 1."""
    n = 2
    u = np.zeros((1, n))
    x = np.array([[x_i, x_j]])
    v = np.array([[v_i, v_j]])
    member = np.ones((1, n), bool)
    rank = np.array([[rank_i, rank_j]])
    receiver, sender = np.array([0, 1]), np.array([1, 0])
    view_x = np.array([[x_j, x_i]])
    view_v = np.array([[v_j, v_i]])
    ages = np.array([[age, age]])
    conflicts = np.array([[False, conflict], [conflict, False]])
    a_min, a_max = np.full(n, -6.0), np.full(n, 3.0)
    links = GuardLinks.of(receiver, sender, conflicts, safe_age(4.0, a_min, a_max), a_min, np.full(n, 5.0),
                          np.full(n, 7.0))
    return guard_commands(StaleGuard(1.0, 0.5), u, x, v, member, rank, view_x, view_v, ages, receiver, sender, links,
                          a_min)[0, 0]


def test_guard_brakes_to_the_stop_line_on_stale_unproven_information():
    # i 12 m before the CA at 10 m/s; j's 2 s old beacon: in the CA, 1 m/s (no proof it cleared)
    u = _pair(-12.0, 10.0, 3.0, 1.0, 2.0)
    assert u == pytest.approx(-100 / (2 * 11.0))


def test_guard_leaves_fresh_proven_or_non_conflicting_cases_alone():
    assert _pair(-12.0, 10.0, 3.0, 1.0, 0.1) == 0.0  # fresh (age < tau_safe)
    # 10 m/s, 2 s old: at least 100 / 12 = 8.3 m on (it may have stopped), its rear 8.3 > 7 m: cleared
    assert _pair(-12.0, 10.0, 5.0, 10.0, 2.0) == 0.0
    assert _pair(-12.0, 10.0, 3.0, 10.0, 2.0) < 0.0  # from 3 m: 6.3 m, not proven
    assert _pair(-12.0, 10.0, 3.0, 1.0, 2.0, conflict=False) == 0.0
    assert _pair(-12.0, 10.0, 3.0, 1.0, 2.0, rank_i=0, rank_j=1) == 0.0  # i crosses first
    assert _pair(-40.0, 10.0, 3.0, 1.0, 2.0) == 0.0  # far: stopping needs < share |a_min| yet
    assert _pair(-5.0, 10.0, 3.0, 1.0, 2.0) == 0.0  # cannot stop before the CA: committed


@pytest.mark.slow
def test_junction_stale_guard_removes_the_conflicts_of_junction_stale():
    """Runs 25 and 30 of junction-stale conflict (found by a sweep of runs 0-33: 25, 30 and
    33 do); with the guard neither does, and every vehicle still clears the CA."""
    from platoonlab.junction.metrics import crossing_metrics
    from platoonlab.junction.run import execute_junction
    from platoonlab.scenario.load import load

    runs = range(25, 31, 5)
    plain = execute_junction(load("junction-stale", ["baseline=false"]), runs=runs).results
    guarded = execute_junction(load("junction-stale-guard", ["baseline=false"]), runs=runs).results
    for before, after in zip(plain, guarded):
        assert crossing_metrics(before)["conflicts"] >= 1
        m = crossing_metrics(after)
        assert m["conflicts"] == 0
        assert m["cleared"] == len(after.vehicles)
