"""Certificates on cases with known answers: sound reference conditions, the seed's
printed conditions measured against exact margins, and the independent check."""

import copy

import numpy as np
import pytest

from platoonlab.analysis.certificates import (l2_gain_at_constant_delay, largest_certified_delay,
                                              reference_check, reference_l2_gain, reference_stability)
from platoonlab.analysis.closed_loop import ClosedLoop, DelayTerm, box_vertices, consensus_closed_loop
from platoonlab.analysis.seed_theorems import (largest_theorem3_delay, theorem1, theorem1_check,
                                               theorem1_condition, theorem2)
from platoonlab.network.topology import Links, adjacency
from tests.helpers import exact_delay_margin

T, GAINS = 0.5, (1.0, 2.0, 0.5)


def scalar(a: float) -> ClosedLoop:
    """x' = -a x(t - tau): exact delay margin pi / (2 a)."""
    return ClosedLoop(np.zeros((1, 1)), (DelayTerm(np.array([[-a]]), "leader", (0,)),), np.ones((1, 1)))


def lpf(n: int, gains=GAINS, grouping="single") -> ClosedLoop:
    return consensus_closed_loop(Links.from_adjacency(adjacency("lpf", n)), np.full(n, T), gains, grouping)


def test_closed_loop_of_one_follower_matches_the_seed():
    loop = lpf(2)
    np.testing.assert_array_equal(loop.A0, [[0, 1, 0], [0, 0, 1], [0, 0, -1 / T]])
    (term,) = loop.terms
    np.testing.assert_allclose(term.matrix[2], [-GAINS[0] / T, -GAINS[1] / T, -GAINS[2] / T])
    assert term.kind == "leader" and (loop.q, loop.m) == (1, 0)
    # Delay-free: the roots of T s^3 + (1 + gamma) s^2 + beta s + rho.
    roots = np.sort_complex(np.roots([T, 1 + GAINS[2], GAINS[1], GAINS[0]]))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(loop.F)), roots, atol=1e-9)


def test_groupings_split_the_same_closed_loop_into_delay_terms():
    loops = {g: lpf(4, grouping=g) for g in ("single", "common", "per-link")}
    assert [len(loops[g].terms) for g in ("single", "common", "per-link")] == [1, 2, 5]
    assert (loops["common"].q, loops["common"].m) == (1, 1)
    for loop in loops.values():  # the delay-free loop does not depend on the grouping
        np.testing.assert_allclose(loop.F, loops["single"].F)


def test_a_stable_delay_free_loop_is_certified_and_an_unstable_one_is_not():
    assert reference_stability(lpf(3), 0.0).feasible
    assert not reference_stability(lpf(3, gains=(1.0, -2.0, 0.5)), 0.0).feasible
    assert not reference_stability(scalar(-1.0), 0.0).feasible  # x' = +x: unstable


@pytest.mark.parametrize("a", [0.5, 1.0, 5.0])
def test_scalar_reference_margin_is_sound_and_close(a):
    exact = np.pi / (2 * a)
    cert = largest_certified_delay(reference_stability, scalar(a), 0.0, high=4 * exact, resolution=exact / 500)
    assert cert.feasible and cert.margin < 0
    assert 0.85 * exact <= cert.value <= exact  # Jensen gives sqrt(2)/a = 0.90 of the exact margin


@pytest.mark.parametrize("n, links", [(2, 1.0), (4, 2.0)])
def test_platoon_reference_never_exceeds_the_exact_margin(n, links):
    cert = largest_certified_delay(reference_stability, lpf(n), 0.0, high=1.0)
    exact = min(exact_delay_margin(1.0, GAINS, T), exact_delay_margin(links, GAINS, T))
    assert cert.feasible and 0.85 * exact <= cert.value <= exact
    assert cert.solver in ("CLARABEL", "SCS", "MOSEK")


def test_beyond_the_exact_margin_no_reference_certificate_is_accepted():
    assert not reference_stability(lpf(4), 0.45).feasible  # exact margin 0.409 s


def test_a_rate_bound_or_fast_variation_only_shrinks_the_certified_delay():
    loop = lpf(3)
    slow = largest_certified_delay(reference_stability, loop, 0.0, high=1.0).value
    varying = largest_certified_delay(reference_stability, loop, lambda h: h / 2, high=1.0).value
    fast = largest_certified_delay(reference_stability, loop, None, high=1.0).value
    assert 0 < fast <= varying <= slow


def test_the_independent_check_rejects_a_tampered_certificate():
    loop = lpf(3)
    cert = reference_stability(loop, 0.3)
    assert cert.feasible and reference_check([loop], 0.3, 0.0, cert.matrices) == pytest.approx(cert.margin)
    tampered = copy.deepcopy(cert.matrices)
    tampered["P"][0, 0] = -tampered["P"][0, 0]
    assert reference_check([loop], 0.3, 0.0, tampered) > 0
    assert reference_check([loop], 0.6, 0.0, cert.matrices) > 0  # the same matrices at a longer delay


def test_gain_box_certificate_holds_at_every_vertex_and_is_no_larger_than_any_vertex_alone():
    low, high = np.array([[1.0, 2.0, 0.5]]), np.array([[1.5, 3.0, 1.0]])
    links = Links.from_adjacency(adjacency("lpf", 2))
    loops = [consensus_closed_loop(links, np.full(2, T), v) for v in box_vertices(low, high)]
    assert len(loops) == 8
    box = largest_certified_delay(reference_stability, loops, 0.0, high=1.0)
    singles = [largest_certified_delay(reference_stability, loop, 0.0, high=1.0).value for loop in loops]
    assert box.feasible and box.value <= min(singles) + 1e-9
    from platoonlab.analysis.certificates import largest_certified_delay_over_vertices

    fast = largest_certified_delay_over_vertices(reference_stability, loops, 0.0, high=1.0)
    assert fast.feasible and 0.8 * box.value <= fast.value <= min(singles) + 1e-9
    assert reference_check(loops, fast.value, 0.0, fast.matrices) < 0  # one functional for every vertex


def test_reference_l2_gain_is_an_upper_bound_of_the_exact_one():
    loop = lpf(3)
    cert = reference_l2_gain(loop, 0.1)
    exact = max(l2_gain_at_constant_delay(loop, tau) for tau in (0.0, 0.05, 0.1))
    assert cert.feasible and exact <= cert.value <= 1.2 * exact


# The seed's printed conditions, measured against exact answers (findings, see docs/certificates.md).

def test_theorem1_as_printed_certifies_the_same_delay_for_every_eta():
    loop = lpf(3)
    taus = [largest_certified_delay(theorem1_condition, loop, 0.0, high=2.0, resolution=0.01, eta=eta).value
            for eta in (0.1, 1.0, 10.0)]
    assert max(taus) - min(taus) <= 0.011  # Q -> eta Q maps the solutions onto each other


def test_theorem1_as_printed_is_not_time_scale_invariant():
    # For x' = -a x(t - tau) the printed LMIs reduce to tau* < 1/sqrt(1.5) for every a:
    # sound for a = 1 (exact 1.571 s), above the exact margin for a = 5 (0.314 s).
    for a in (1.0, 5.0):
        cert = largest_certified_delay(theorem1_condition, scalar(a), 0.0, high=3.0, resolution=1e-3)
        assert cert.value == pytest.approx(1 / np.sqrt(1.5), abs=2e-3)
        assert theorem1_check([scalar(a)], cert.value, 0.0, 1.0, cert.matrices) < 0  # not a solver artefact
    assert 1 / np.sqrt(1.5) > np.pi / (2 * 5.0)


def test_theorem2_as_printed_gives_an_attenuation_below_the_exact_l2_gain():
    loop = lpf(3)
    printed = theorem2(loop, 0.1)
    assert printed.feasible  # its LMIs hold ...
    assert printed.value < 0.1 * l2_gain_at_constant_delay(loop, 0.1)  # ... at a gamma no system attains


def test_theorem3_as_read_is_sound_for_a_slow_loop_and_not_for_a_fast_one():
    slow, fast = largest_theorem3_delay(scalar(1.0)), largest_theorem3_delay(scalar(5.0))
    assert slow.feasible and slow.value == pytest.approx(1.0, abs=1e-3) and slow.value < np.pi / 2
    assert fast.value == pytest.approx(10 / 26, abs=1e-3) and fast.value > np.pi / 10


def test_theorem1_solution_passes_its_check_in_the_original_form():
    cert = theorem1(lpf(3), 0.1)
    assert cert.feasible and cert.margin < 0
    assert theorem1_check([lpf(3)], 0.1, 0.0, 1.0, cert.matrices) == pytest.approx(cert.margin)


def test_resilient_closed_loop_of_one_follower_is_the_undelayed_third_order_loop():
    from platoonlab.analysis.closed_loop import resilient_closed_loop

    b, k = 3.0, 2.0
    loop = resilient_closed_loop(Links.from_adjacency(adjacency("lpf", 2)), np.full(2, T), b, k)
    assert loop.terms == ()  # the leader link carries no delayed term (age compensation)
    roots = np.sort_complex(np.roots([T, 1.0, b, k]))  # T s^3 + s^2 + b s + k
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(loop.F)), roots, atol=1e-9)
    three = resilient_closed_loop(Links.from_adjacency(adjacency("lpf", 3)), np.full(3, T), b, k)
    (term,) = three.terms  # follower 2 <- follower 1, weight k alpha / Delta = k / 2 on its position
    assert term.kind == "neighbour" and term.matrix[5, 0] == pytest.approx(k / 2 / T)
    assert np.count_nonzero(term.matrix) == 1


@pytest.mark.parametrize("a", [1.0, 5.0])
def test_collocation_margin_of_the_scalar_delay_equation(a):
    from platoonlab.analysis.spectrum import collocation_delay_margin as spectral

    assert spectral(scalar(a), high=4 / a, resolution=1e-5) == pytest.approx(np.pi / (2 * a), rel=1e-4)


def test_collocation_margin_of_a_platoon_matches_its_characteristic_equation():
    from platoonlab.analysis.spectrum import collocation_delay_margin as spectral

    exact = min(exact_delay_margin(1.0, GAINS, T), exact_delay_margin(2.0, GAINS, T))
    assert spectral(lpf(4), high=1.0, resolution=1e-5) == pytest.approx(exact, abs=1e-4)
    # BLF is not triangular: the reference certificate stays below its spectral margin.
    blf = consensus_closed_loop(Links.from_adjacency(adjacency("blf", 4)), np.full(4, T), GAINS, "single")
    margin = spectral(blf, high=1.0)
    cert = largest_certified_delay(reference_stability, blf, 0.0, high=1.0)
    assert 0 < cert.value <= margin


# Soundness labels, the scaling argument, and the per-eigenvalue certificate.

def _scaled(loop: ClosedLoop, c: float) -> ClosedLoop:
    """The loop with time scaled by 1/c: x'(t) = c A_0 x + c A_d x(t - tau) (c times faster)."""
    return ClosedLoop(c * loop.A0, tuple(DelayTerm(c * t.matrix, t.kind, t.links) for t in loop.terms), loop.E,
                      loop.grouping)


def test_scaling_time_leaves_printed_theorem1_unchanged_while_the_true_margin_shrinks():
    # docs/certificates.md: (P, Q, R) -> (P, cQ, cR) maps Theorem 1's solutions for (A_0, C) onto
    # (c A_0, c C) at the same tau*, while x(t) -> x(c t) maps the margin tau onto tau / c.
    from platoonlab.analysis.exact_margin import exact_delay_margin as exact

    loop, c = lpf(2), 4.0
    printed = [largest_certified_delay(theorem1_condition, lp, 0.0, high=3.0, resolution=2e-3).value
               for lp in (loop, _scaled(loop, c))]
    true = [exact(lp).value for lp in (loop, _scaled(loop, c))]
    assert printed[1] == pytest.approx(printed[0], abs=4e-3)
    assert true[1] == pytest.approx(true[0] / c, rel=1e-9)
    assert printed[1] > true[1]  # so the printed condition is above the true margin of the fast loop
    sound = [largest_certified_delay(reference_stability, lp, 0.0, high=2 * t, resolution=t / 200).value
             for lp, t in zip((loop, _scaled(loop, c)), true)]
    assert sound[1] == pytest.approx(sound[0] / c, rel=0.02) and sound[0] <= true[0]  # consistent: 1/c


def test_every_condition_says_whether_it_is_sound_and_printed_ones_are_never_accepted():
    loop = lpf(3)
    ref = reference_stability(loop, 0.1).summary()
    th1 = theorem1(loop, 0.1).summary()
    th2 = theorem2(loop, 0.1).summary()
    assert ref["sound"] and ref["accepted"] and "Jensen" in ref["why"]
    for printed in (th1, th2):
        assert printed["lmis_hold"] and not printed["sound"] and not printed["accepted"]
        assert "as transcribed" in printed["condition"] and "not a proof" in printed["why"]
    th3 = largest_theorem3_delay(scalar(1.0)).summary()
    assert th3["lmis_hold"] and not th3["accepted"] and not th3["sound"]


def _modal(n, topology="lpf", d=0.0):
    from platoonlab.analysis.certificates import largest_modal_certified_delay
    from platoonlab.analysis.exact_margin import exact_delay_margin as exact
    from platoonlab.analysis.modal import modal_form

    loop = consensus_closed_loop(Links.from_adjacency(adjacency(topology, n)), np.full(n, T), GAINS, "single")
    form = modal_form(loop)
    margin = exact(loop).value
    return loop, form, margin, largest_modal_certified_delay([form], d, 1.05 * margin, 1e-3)


@pytest.mark.parametrize("topology", ["lpf", "pf", "blf", "br"])
def test_per_eigenvalue_certificate_is_below_the_exact_margin_and_close_to_it(topology):
    loop, form, margin, cert = _modal(6, topology)
    assert cert.feasible and cert.margin < 0 and cert.sound
    assert 0.8 * margin <= cert.value <= margin


def test_per_eigenvalue_certificate_mapped_back_holds_for_the_original_platoon():
    # x = (U D_eps (x) I) xi: the LK matrices of the original coordinates are T^-T (.) T^-1; the
    # reference LMIs of the original loop (the whole platoon, 3 followers) hold at them.
    loop, form, margin, cert = _modal(4, "lpf")
    eps = cert.parameters["coupling_eps"]
    from platoonlab.analysis.certificates import _block_diagonal

    groups = form.distinct()
    mats = _block_diagonal(form, cert.matrices["modes"], groups, 0.0)
    level = np.zeros(3)
    for b, idx in enumerate(form.blocks):
        level[list(idx)] = b
    Ti = np.linalg.inv(np.kron(form.U @ np.diag(eps ** level), np.eye(3)))
    back = {k: ([Ti.T @ m @ Ti for m in v] if isinstance(v, list) else Ti.T @ v @ Ti) for k, v in mats.items()}
    assert reference_check([loop], cert.value, 0.0, back) < 0
    assert reference_check([loop], 1.1 * margin, 0.0, back) > 0  # not at a delay beyond the exact margin
    tampered = [dict(m) for m in cert.matrices["modes"]]
    tampered[0] = {**tampered[0], "R": [-tampered[0]["R"][0]]}
    from platoonlab.analysis.certificates import modal_full_check

    assert modal_full_check([form], cert.value, 0.0, tampered, groups)[0] > 0


def test_infeasible_inaccurate_is_not_sent_to_the_next_solver(monkeypatch):
    from platoonlab.analysis import lmi

    calls = []

    class Stub:
        status = None

        def solve(self, solver):
            calls.append(solver)
            self.status = "infeasible_inaccurate"

        def variables(self):  # small: solved in process
            return []

    used, status, _ = lmi.solve(Stub())
    assert status == "infeasible_inaccurate" and calls == [lmi.solver_chain()[0]]
