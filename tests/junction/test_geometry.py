"""Junction geometry on hand-checked cases."""

import numpy as np
import pytest

from platoonlab.junction.geometry import ARMS, TURNS, Junction, Route, conflict, conflict_table, destination

J = Junction(arm_length=100.0, lane_width=3.5, ca_size=7.0)


def test_path_lengths():
    # Straight: 2 (100 - 3.5) + 7; right: quarter circle of radius 3.5 - 1.75; left: of 3.5 + 1.75.
    assert Route(J, "S", "straight").length == pytest.approx(2 * 96.5 + 7.0)
    assert Route(J, "S", "right").inside == pytest.approx(np.pi / 2 * 1.75)
    assert Route(J, "E", "left").inside == pytest.approx(np.pi / 2 * 5.25)
    for arm in ARMS:
        for turn in TURNS:
            r = Route(J, arm, turn)
            pts = r.point(np.linspace(0, r.length, 20001))
            polyline = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
            assert polyline == pytest.approx(r.length, rel=1e-6)  # the parametrization is by arc length


def test_paths_start_and_end_on_the_right_lanes():
    r = Route(J, "S", "right")
    np.testing.assert_allclose(r.point([0.0, r.s_in, r.s_out, r.length]),
                               [[1.75, -100.0], [1.75, -3.5], [3.5, -1.75], [100.0, -1.75]], atol=1e-12)
    left = Route(J, "S", "left")
    np.testing.assert_allclose(left.point([left.s_out, left.length]), [[-3.5, 1.75], [-100.0, 1.75]], atol=1e-12)
    # From E (westbound, y = +1.75) straight on leaves westwards on the same lane.
    np.testing.assert_allclose(Route(J, "E", "straight").point([0.0]), [[100.0, 1.75]], atol=1e-12)
    assert [destination("S", t) for t in TURNS] == ["N", "E", "W"]
    assert [destination("E", t) for t in TURNS] == ["W", "N", "S"]


def test_conflict_table_of_a_four_arm_junction():
    S, N, E, W = (lambda t, a=a: Route(J, a, t) for a in "SNEW")
    assert not conflict(S("straight"), N("straight"))  # opposite straights: parallel lanes 3.5 m apart
    assert conflict(S("straight"), E("straight"))  # crossing straights
    assert not conflict(S("right"), N("right"))  # both right turns stay in their corners
    assert not conflict(S("right"), E("straight"))  # the right turn stays in its corner, 3.5 m from that lane
    assert conflict(S("right"), W("straight"))  # merge into the same eastbound exit lane
    assert conflict(S("left"), N("straight"))  # a left turn crosses the oncoming straight
    assert conflict(S("straight"), S("left"))  # same entry lane
    routes = [Route(J, a, t) for a in ARMS for t in TURNS]
    table = conflict_table(routes)
    assert np.array_equal(table, table.T) and not table.diagonal().any()
    # A right turn conflicts with the fewest routes: its own arm's two, plus the merges into its exit.
    counts = table.sum(axis=1)
    rights = [i for i, r in enumerate(routes) if r.turn == "right"]
    assert max(counts[rights]) < min(counts[[i for i, r in enumerate(routes) if r.turn == "left"]])
