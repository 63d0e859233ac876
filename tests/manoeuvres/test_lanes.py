"""The lane change's trajectory (docs/manoeuvres.md eqs. 1-3) and the target lane's safety check (eq. 4)."""

import numpy as np
import pytest

from platoonlab.manoeuvres.lanes import (Road, lane_of, lateral_position, quintic, radar, shortest_duration,
                                         target_lane_safe)


def test_the_lane_change_takes_its_stated_duration_and_ends_at_rest():
    t = np.linspace(-1.0, 6.0, 70001)
    y = lateral_position(0.0, 3.5, 1.0, 4.0, t)
    assert np.all(y[t <= 1.0] == 0.0) and np.all(y[t >= 5.0] == 3.5)
    inside = (t > 1.0) & (t < 5.0)
    assert np.all((y[inside] > 0.0) & (y[inside] < 3.5))
    speed = np.gradient(y, t)
    assert abs(speed[np.searchsorted(t, 1.0)]) < 1e-6 and abs(speed[np.searchsorted(t, 5.0)]) < 1e-6
    assert np.all(np.diff(y) >= 0.0)  # monotone: never back over the line


def test_peak_lateral_speed_and_acceleration_are_eqs_2_and_3():
    duration, width = 4.0, 3.5
    t = np.linspace(0.0, duration, 400001)
    y = lateral_position(0.0, width, 0.0, duration, t)
    speed = np.gradient(y, t)
    accel = np.gradient(speed, t)
    assert speed.max() == pytest.approx(15.0 / 8.0 * width / duration, rel=1e-6)
    assert np.abs(accel).max() == pytest.approx(10.0 / np.sqrt(3.0) * width / duration**2, rel=1e-4)
    peak_at = t[np.argmax(accel)] / duration
    assert peak_at == pytest.approx(0.5 - np.sqrt(3.0) / 6.0, abs=1e-4)


def test_the_shortest_duration_meets_the_lateral_acceleration_bound():
    duration = shortest_duration(3.5, 1.0)
    t = np.linspace(0.0, duration, 200001)
    accel = np.gradient(np.gradient(lateral_position(0.0, 3.5, 0.0, duration, t), t), t)
    assert np.abs(accel).max() == pytest.approx(1.0, rel=1e-4)


def test_quintic_is_clipped_outside_the_move():
    assert quintic(np.array([-1.0, 0.0, 0.5, 1.0, 2.0])).tolist() == [0.0, 0.0, 0.5, 1.0, 1.0]


def test_lane_of_rounds_to_the_lane_the_centre_is_in():
    road = Road(lane_width=3.5)
    assert lane_of(np.array([0.0, 1.74, 1.76, 3.5, 5.0]), road).tolist() == [0, 0, 1, 1, 1]


def _one(ego_r, ego_v, other_r, other_v, other_y=3.5):
    road = Road()
    position = np.array([[ego_r, other_r]])
    speed = np.array([[ego_v, other_v]])
    y = np.array([[0.0, other_y]])
    return bool(target_lane_safe(np.array([0]), np.array([1]), position, speed, y, np.full(2, 4.0), road)[0])


def test_the_target_lane_check_by_hand():
    # Ahead at 25 m/s both: needs gap >= 2 + 1 s * 25 = 27 m (gap = r_j - 4 - r_i).
    assert _one(0.0, 25.0, 31.0, 25.0)  # gap 27 m
    assert not _one(0.0, 25.0, 30.9, 25.0)  # gap 26.9 m
    # Behind at 25 m/s: gap = r_i - 4 - r_j >= 27 m.
    assert _one(0.0, 25.0, -31.0, 25.0)
    assert not _one(0.0, 25.0, -30.9, 25.0)
    # A vehicle behind closing at 10 m/s: 60 m is enough for its time gap (2 + 1 * 35 = 37 m)
    # but closes below s0 within the 4 s move if gap + (25 - 35) 4 < 2: gap < 42 m.
    assert not _one(0.0, 25.0, -45.9, 35.0)  # gap 41.9 m
    assert _one(0.0, 25.0, -46.1, 35.0)
    # A vehicle in another lane (two lanes away) does not count.
    assert _one(0.0, 25.0, 1.0, 25.0, other_y=7.0)


def test_radar_sees_the_nearest_laterally_overlapping_vehicle_ahead():
    road = Road()
    position = np.array([[100.0, 50.0, 80.0, 60.0]])
    speed = np.array([[20.0, 21.0, 22.0, 23.0]])
    y = np.array([[0.0, 0.0, 3.5, 1.0]])  # vehicle 3 is half a lane over: it overlaps vehicle 1
    gap, v_ahead, seen = radar(position, speed, y, np.full(4, 4.0), road)
    assert seen[0].tolist() == [-1, 3, -1, 0]
    assert gap[0, 1] == pytest.approx(60.0 - 4.0 - 50.0)
    assert gap[0, 3] == pytest.approx(100.0 - 4.0 - 60.0)
    assert np.isinf(gap[0, 0]) and np.isinf(gap[0, 2])
    assert v_ahead[0, 1] == 23.0


def test_a_leavers_lane_change_in_a_run_keeps_its_duration_and_lateral_acceleration():
    import dataclasses

    from platoonlab.core.rng import run_keys
    from platoonlab.manoeuvres import builtin, simulate

    setup = builtin("leave-middle", ["simulation.duration=12"])
    setup = dataclasses.replace(setup, record_every=1)
    result = simulate(setup, run_keys(0, 1))
    y = result.y[:, 0, 2]
    moving = np.flatnonzero((y > 0.0) & (y < setup.road.lane_width))
    assert moving.size and y[-1] == setup.road.lane_width
    duration = (moving[-1] - moving[0] + 2) * setup.dt  # from the last instant at 0 to the first at W
    assert duration == pytest.approx(setup.road.change_duration, abs=1.5 * setup.dt)
    accel = np.diff(y, 2) / setup.dt**2
    bound = 10.0 / np.sqrt(3.0) * setup.road.lane_width / setup.road.change_duration**2
    assert np.abs(accel).max() <= bound * 1.001 and np.abs(accel).max() > 0.99 * bound


def _radar_by_definition(r, v, y, length, width):
    """The nearest vehicle ahead (r_j > r_i) whose lateral extent overlaps, by its gap
    r_j - L_j - r_i, the lowest index on a tie."""
    n = r.size
    out = []
    for i in range(n):
        ahead = [(r[j] - length[j] - r[i], j) for j in range(n)
                 if j != i and abs(y[i] - y[j]) < width and r[j] > r[i]]
        out.append(min(ahead) if ahead else (np.inf, -1))
    return out


def test_one_pass_over_pairs_gives_every_radar_and_contact_by_their_definitions():
    from platoonlab.manoeuvres.lanes import sense

    rng = np.random.default_rng(7)
    width = Road().vehicle_width
    for _ in range(300):
        n = int(rng.integers(2, 9))
        r = rng.integers(0, 12, n) * 2.0  # a coarse grid: equal positions and equal gaps occur
        length = rng.choice([2.0, 4.0, 6.0], n)
        y = rng.choice([0.0, 1.0, 3.5], n)
        v = rng.uniform(10.0, 30.0, n)
        gap, v_ahead, seen = np.empty(n), np.empty(n), np.empty(n, np.int64)
        before = rng.random((n, n)) < 0.3
        contact = before.copy()
        smallest, onsets = sense(r, v, y, length, width, gap, v_ahead, seen, contact)
        for i, (g, j) in enumerate(_radar_by_definition(r, v, y, length, width)):
            assert (gap[i], seen[i], v_ahead[i]) == (g, j, v[j] if j >= 0 else v[i])
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if abs(y[i] - y[j]) < width]
        clearance = {(i, j): max(r[j] - length[j] - r[i], r[i] - length[i] - r[j]) for i, j in pairs}
        touching = {p for p, g in clearance.items() if g <= 0.0}
        assert smallest == min(clearance.values(), default=np.inf)
        assert onsets == sum(1 for p in touching if not before[p])
        assert all(contact[i, j] == ((i, j) in touching) for i in range(n) for j in range(i + 1, n))
