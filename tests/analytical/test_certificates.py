"""The reference LMI certificate: sound (never above the exact margin), checked independently."""

import warnings

import numpy as np
import pytest

from platoonlab.analysis.certificates import certify, check, closed_loop, largest_certified_delay
from platoonlab.network.topology import adjacency
from tests.helpers import exact_delay_margin

T, GAINS = 0.5, (1.0, 2.0, 0.5)


def exact_margin(k: float) -> float:
    return exact_delay_margin(k, GAINS, T)


def test_closed_loop_matrices_of_one_follower():
    A0, Ad = closed_loop(adjacency("lpf", 2), np.full(2, T), GAINS)
    np.testing.assert_array_equal(A0, [[0, 1, 0], [0, 0, 1], [0, 0, -1 / T]])
    np.testing.assert_allclose(Ad, [[0, 0, 0], [0, 0, 0], [-GAINS[0] / T, -GAINS[1] / T, -GAINS[2] / T]])
    # Delay-free: the roots of T s^3 + (1 + gamma) s^2 + beta s + rho.
    roots = np.sort_complex(np.roots([T, 1 + GAINS[2], GAINS[1], GAINS[0]]))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A0 + Ad)), roots, atol=1e-9)


@pytest.mark.parametrize("n, links", [(2, 1.0), (4, 2.0)])
def test_certified_delay_never_exceeds_the_exact_margin(n, links):
    A0, Ad = closed_loop(adjacency("lpf", n), np.full(n, T), GAINS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cert = largest_certified_delay(A0, Ad, high=1.0)
    exact = min(exact_margin(1.0), exact_margin(links))
    assert cert.feasible and cert.margin < 0
    assert 0.85 * exact <= cert.tau <= exact  # sound, and not far from exact (Jensen's conservatism)
    # The independent check: recomputed at the returned matrices, every LMI holds.
    assert check(A0, Ad, cert.tau, cert.P, cert.Q, cert.R) == pytest.approx(cert.margin)
    assert cert.solver in ("CLARABEL", "SCS")


def test_beyond_the_exact_margin_no_certificate_is_accepted():
    A0, Ad = closed_loop(adjacency("lpf", 4), np.full(4, T), GAINS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cert = certify(A0, Ad, 0.45)  # exact margin 0.409 s
    assert not cert.feasible
