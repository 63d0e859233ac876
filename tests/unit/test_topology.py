import numpy as np
import pytest

from platoonlab.core.errors import InputError
from platoonlab.network.topology import Links, adjacency


def test_named_topologies_for_four_vehicles():
    lpf = adjacency("lpf", 4)
    assert lpf.tolist() == [[0, 0, 0, 0], [1, 0, 0, 0], [1, 1, 0, 0], [1, 0, 1, 0]]
    pf = adjacency("pf", 4)
    assert pf.tolist() == [[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]
    blf = adjacency("blf", 4)
    assert blf.tolist() == [[0, 0, 0, 0], [1, 0, 1, 0], [1, 1, 0, 1], [1, 0, 1, 0]]
    br = adjacency("br", 4, weight=0.5)
    assert br.tolist() == [[0, 0, 0, 0], [0.5, 0, 0.5, 0.5], [0.5, 0.5, 0, 0.5], [0.5, 0.5, 0.5, 0]]


@pytest.mark.parametrize("kind", ["lpf", "pf", "blf", "br"])
@pytest.mark.parametrize("n", [2, 3, 8, 30])
def test_any_size_is_reachable_and_links_round_trip(kind, n):
    alpha = adjacency(kind, n)
    links = Links.from_adjacency(alpha)
    np.testing.assert_array_equal(links.adjacency(), alpha)
    assert np.all(alpha[0] == 0)


def test_unreachable_leader_is_refused_with_the_vehicles_named():
    matrix = [[0, 0, 0], [1, 0, 0], [0, 0, 0]]  # vehicle 2 hears nobody
    with pytest.raises(InputError, match=r"not globally reachable.*2"):
        adjacency("custom", 3, matrix=matrix)
    cyc = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]]  # 2 and 3 only hear each other
    with pytest.raises(InputError, match="2, 3"):
        adjacency("custom", 4, matrix=cyc)


def test_custom_weights_and_shape_checks():
    alpha = adjacency("custom", 3, matrix=[[0, 0, 0], [2.0, 0, 0], [0.5, 1.5, 0]])
    assert Links.from_adjacency(alpha).weight.tolist() == [2.0, 0.5, 1.5]
    with pytest.raises(InputError, match="3x3"):
        adjacency("custom", 3, matrix=[[0, 0], [1, 0]])
    with pytest.raises(InputError, match="row 0"):
        adjacency("custom", 2, matrix=[[0, 1], [1, 0]])
