"""The virtual platoon's finite-time controller and the crossing's safety."""

import numpy as np
import pytest

from platoonlab.core.rng import run_keys
from platoonlab.junction.crossing import CrossingVehicle, FiniteTimeGains, simulate_crossing
from platoonlab.junction.geometry import Junction, Route
from platoonlab.junction.metrics import crossing_metrics, occupancy
from platoonlab.network.beacons import BeaconConfig
from platoonlab.network.channel import LinkChannelParams


def channel(n, low=0.0, high=0.0, loss=0.0, period=1):
    E = n * (n - 1)
    z = np.zeros(E)
    params = LinkChannelParams(p=z, r=z + 1, loss_good=z + loss, loss_bad=z + loss, latency_low=z + low,
                               latency_high=z + high)
    return BeaconConfig(period, np.arange(n) % period, params)


def settling_times(gains, dt=0.001):
    """Two vehicles from two arms, delay-free: when |formation error| stays below 1e-1 ... 1e-7."""
    j = Junction(arm_length=400.0, cz_radius=390.0)
    vehicles = [CrossingVehicle(Route(j, "S", "straight"), 2000, 5.0, -20, 20, 40, 10.0, s0=0.0, v0=10.0),
                CrossingVehicle(Route(j, "E", "straight"), 2000, 5.0, -20, 20, 40, 10.0, s0=0.0, v0=12.0)]
    res = simulate_crossing(j, vehicles, gains, dt, 30.0, channel(2), run_keys(0, 1))
    first, second = np.argsort(res.rank[-1, 0])
    slot = vehicles[first].route.inside + vehicles[first].length + gains.margin
    x, v = res.x[:, 0], res.v[:, 0]
    err = np.abs(x[:, first] - x[:, second] - slot) + np.abs(v[:, first] - v[:, second]) + np.abs(
        v[:, first] - gains.crossing_speed)
    err[res.rank[:, 0].min(axis=1) < 0] = np.inf  # before both joined
    out = []
    for threshold in (1e-1, 1e-3, 1e-5, 1e-7):
        above = np.flatnonzero(err >= threshold)
        out.append(res.time[above[-1] + 1] if above[-1] + 1 < res.time.size else np.inf)
    return np.array(out)


def test_finite_time_law_reaches_the_formation_in_finite_time():
    # Each two decades of error cost less time than the previous two: the error hits zero
    # at a finite time (13.1 s here), unlike an exponential decay.
    t = settling_times(FiniteTimeGains(alpha=0.6, k_p=1.0, k_v=1.5))
    assert np.all(np.isfinite(t))
    steps = np.diff(t)
    assert np.all(steps[1:] < steps[:-1]) and steps[-1] < 0.5
    # The near-linear law (alpha -> 1) needs the same ~5.5 s for every two decades.
    linear = np.diff(settling_times(FiniteTimeGains(alpha=0.999, k_p=1.0, k_v=1.5)))
    assert linear.min() > 3.0


def test_the_seeds_printed_exponents_do_not_converge_in_finite_time():
    # Position exponent 2 alpha/(1 + alpha), speed exponent alpha: not homogeneous.
    t = settling_times(FiniteTimeGains(alpha=0.6, k_p=1.0, k_v=1.5, exponents="seed"))
    assert np.isfinite(t[0]) and np.isinf(t[2])  # not even 1e-5 within 30 s


def seed_experiment(junction, offset=0.0):
    """The seed's three vehicles, one per arm, timed to reach the CA together on their own."""
    v = 12.0
    kinds = [("S", "straight", 2100, 4.95, -6.0, 3.0), ("W", "straight", 1850, 4.96, -6.0, 3.0),
             ("N", "left", 9000, 6.2, -4.0, 1.2)]
    vehicles = []
    for k, (arm, turn, mass, length, a_min, a_max) in enumerate(kinds):
        route = Route(junction, arm, turn)
        vehicles.append(CrossingVehicle(route, mass, length, a_min, a_max, 13.9, v, s0=route.s_in - 180.0 + k * offset))
    return vehicles


@pytest.mark.parametrize("latency", [0.0, 0.05])
def test_seed_experiment_crosses_one_at_a_time_and_the_baseline_collides(latency):
    j = Junction()
    vehicles = seed_experiment(j)
    keys = run_keys(3, 10)
    net = channel(3, low=latency / 5, high=latency, loss=0.1 if latency else 0.0, period=10)
    coordinated = simulate_crossing(j, vehicles, FiniteTimeGains(), 0.01, 40.0, net, keys)
    baseline = simulate_crossing(j, vehicles, FiniteTimeGains(), 0.01, 40.0, net, keys, coordinated=False)
    m = crossing_metrics(coordinated, baseline)
    assert m["cleared"] == 30  # every vehicle of every run got through
    assert m["conflicts"] == 0 and m["min_crossing_gap"] > 0.0
    assert m["settled_before_first_entry"] == 1.0
    assert m["conflicts_baseline"] >= 10  # all three arrive together on their own: collisions
    assert m["mean_delay"] > 0.0


def test_occupancy_intervals_follow_the_geometry():
    j = Junction()
    route = Route(j, "S", "straight")
    veh = CrossingVehicle(route, 2000, 5.0, -6, 3, 13.9, 10.0, s0=route.s_in - 50.0)
    res = simulate_crossing(j, [veh, CrossingVehicle(Route(j, "N", "straight"), 2000, 5.0, -6, 3, 13.9, 10.0)],
                            FiniteTimeGains(), 0.01, 20.0, channel(2), run_keys(0, 1), coordinated=False)
    entry, leave = occupancy(res)[0, 0]
    assert entry == pytest.approx(5.0, abs=0.011) and leave == pytest.approx(5.0 + (7.0 + 5.0) / 10.0, abs=0.011)


def two_arms(s0_south, s0_west, v=10.0, v_des=None, a_max=3.0, k_c=0.5):
    j = Junction()
    south, west = Route(j, "S", "straight"), Route(j, "W", "straight")
    vehicles = [CrossingVehicle(south, 2000, 5.0, -6, a_max, 40.0, v if v_des is None else v_des,
                                s0=south.s_in - s0_south, v0=v),
                CrossingVehicle(west, 2000, 5.0, -6, a_max, 40.0, v if v_des is None else v_des,
                                s0=west.s_in - s0_west, v0=v)]
    return j, vehicles, FiniteTimeGains(k_c=k_c)


def test_an_overlap_shorter_than_the_record_period_is_a_conflict():
    # South vehicle occupies the CA over [5.05, 6.25] s (7 m inside + 5 m long at 10 m/s);
    # the west one enters at 6.22 s: a 30 ms overlap. On a 0.1 s grid both read 6.3 s.
    j, vehicles, gains = two_arms(50.5, 62.2)
    assert vehicles[0].route.inside == pytest.approx(7.0)
    for every in (1, 10):
        res = simulate_crossing(j, vehicles, gains, 0.01, 10.0, channel(2), run_keys(0, 1), coordinated=False,
                                record_every=every)
        np.testing.assert_allclose(occupancy(res)[0], [[5.05, 6.25], [6.22, 7.42]], rtol=0, atol=1e-9)
        m = crossing_metrics(res)
        assert m["conflicts"] == 1 and m["min_crossing_gap"] == pytest.approx(-0.03, abs=1e-9)
    # What the recording grid alone (the former metric) saw: no conflict, a 0 s gap.
    from dataclasses import replace

    grid_only = crossing_metrics(replace(res, ca_times=None))
    assert grid_only["conflicts"] == 0 and grid_only["min_crossing_gap"] == pytest.approx(0.0, abs=1e-9)


def test_ca_times_under_constant_acceleration_match_the_closed_form():
    # Saturated at a_max from 5 m/s: x(t) = x0 + v0 t + a t^2 / 2 exactly (the speed ramps
    # linearly in every step), entry where x = 0 and exit where x = inside + L.
    a, v0, d = 1.0, 5.0, 60.0
    j, vehicles, gains = two_arms(d, 400.0, v=v0, v_des=40.0, a_max=a, k_c=100.0)
    res = simulate_crossing(j, vehicles, gains, 0.01, 12.0, channel(2), run_keys(0, 1), coordinated=False,
                            record_every=7)
    assert np.all(res.a[:, 0, 0] == a)  # saturated throughout
    reach = lambda dist: (-v0 + np.sqrt(v0 * v0 + 2 * a * dist)) / a  # noqa: E731
    entry, leave = occupancy(res)[0, 0]
    assert entry == pytest.approx(reach(d), abs=1e-9)
    assert leave == pytest.approx(reach(d + 7.0 + 5.0), abs=1e-9)


def test_junction_safety_metrics_do_not_depend_on_the_record_period():
    j = Junction()
    vehicles = seed_experiment(j, offset=3.0)
    keys = run_keys(5, 3)
    net = channel(3, low=0.01, high=0.05, loss=0.1, period=10)
    out = []
    for every in (1, 10):
        coordinated = simulate_crossing(j, vehicles, FiniteTimeGains(), 0.01, 40.0, net, keys, record_every=every)
        baseline = simulate_crossing(j, vehicles, FiniteTimeGains(), 0.01, 40.0, net, keys, coordinated=False,
                                     record_every=every)
        m = crossing_metrics(coordinated, baseline)
        out.append((m["conflicts"], m["min_crossing_gap"], m["conflicts_baseline"], occupancy(coordinated).tolist()))
    assert out[0] == out[1]
    assert out[0][0] == 0 and out[0][1] > 0.0 and out[0][2] > 0
