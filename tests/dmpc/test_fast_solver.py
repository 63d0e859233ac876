"""The fast DMPC solver (condensed QP on DAQP, exact terminal set) against the cvxpy reference.

The cost and the constraints are evaluated here from (u, x) and the data directly, not from
either solver's matrices.
"""

import warnings

import numpy as np
import pytest

from platoonlab.control.dmpc import problem as problem_module
from platoonlab.control.dmpc.controller import SOLVED
from platoonlab.control.dmpc.fast import FastFollowerProblem
from platoonlab.control.dmpc.model import DmpcVehicle
from platoonlab.control.dmpc.problem import Bounds, FollowerProblem
from platoonlab.control.dmpc.terminal import terminal_ingredients
from platoonlab.core.errors import InputError
from platoonlab.scenario.load import load
from tests.dmpc.helpers import NO_DELAY, run

T, N = 0.1, 20
Q, R, M, NW = 4 * np.eye(3), 0.1, np.eye(3), 0.1 * np.eye(3)
# The reference with tight interior-point tolerances (on an active second-order cone the
# default 1e-8 gap leaves ~1e-5 in u).
TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11, "tol_ktratio": 1e-9}


def problem_args(varsigma, n_nb, eps, offsets=None, bounds=Bounds(), jerk_per_step=True, weight=0.01):
    A, B = DmpcVehicle(varsigma).discrete(T)
    P = terminal_ingredients(A, B, Q, np.array([[R]])).P
    offsets = offsets if offsets is not None else [np.array([-5.0 * (k + 1), 0.0, 0.0]) for k in range(n_nb)]
    return (A, B, P, T, N, Q, R, M, NW, [weight] * n_nb, offsets, bounds, eps, jerk_per_step)


def cost(args, data, u, x):
    """Eq. (22) from the trajectory."""
    A, B, P, _, _, Q_, R_, M_, Nw, weights, offsets, *_ = args
    x0, x_des, u_des, x_own, x_nb = data
    J = 0.0
    for p in range(N):
        e = x[:, p] - x_des[:, p]
        J += e @ Q_ @ e + R_ * (u[p] - u_des[p]) ** 2 + (x[:, p] - x_own[:, p]) @ M_ @ (x[:, p] - x_own[:, p])
        for w, xj, d in zip(weights, x_nb, offsets):
            g = x[:, p] - xj[:, p] - d
            J += w * g @ Nw @ g
    e = x[:, N] - x_des[:, N]
    return J + e @ P @ e


def check_feasible(args, data, u, x, tol=1e-7):
    A, B, P, T_, _, _, _, _, _, _, _, bounds, eps, per_step = args
    np.testing.assert_allclose(x[:, 0], data[0], atol=1e-12)
    np.testing.assert_allclose(x[:, 1:], A @ x[:, :-1] + B @ u[None, :], atol=1e-9)
    js = 1.0 if per_step else T_
    assert bounds.u[0] - tol <= u.min() and u.max() <= bounds.u[1] + tol
    assert bounds.v[0] - tol <= x[1, 1:].min() and x[1, 1:].max() <= bounds.v[1] + tol
    assert bounds.a[0] - tol <= x[2, 1:].min() and x[2, 1:].max() <= bounds.a[1] + tol
    da = np.diff(x[2])
    assert bounds.jerk[0] * js - tol <= da.min() and da.max() <= bounds.jerk[1] * js + tol
    e = x[:, N] - data[1][:, N]
    assert np.sqrt(e @ P @ e) <= eps * (1 + 1e-8)


def compare(args, data):
    """Solve with both; check agreement. Returns the fast problem (for its record)."""
    ref, fast = FollowerProblem(*args), FastFollowerProblem(*args)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out_ref = ref.solve(*data, **TIGHT)
    out = fast.solve(*data)
    assert (out is None) == (out_ref is None), (fast.status, ref.status)
    if out is None:
        return fast
    (u, x), (u_ref, x_ref) = out, out_ref
    scale = max(1.0, np.abs(u_ref).max())
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-5 * max(1.0, np.abs(x_ref).max()))
    check_feasible(args, data, u, x)
    J, J_ref = cost(args, data, u, x), cost(args, data, u_ref, x_ref)
    # The reference is an interior-point solution (feasible to ~1e-8): equal costs up to that.
    assert abs(J - J_ref) <= 1e-6 * max(1.0, abs(J_ref))
    assert fast.status == "optimal" and fast.solver in ("daqp", "daqp+mu", "clarabel")
    assert np.isfinite(fast.solve_time) and fast.iterations >= 1
    return fast


def paper_solves(steps):
    """The (constructor args, solve data) of every solve of the paper example's first steps."""
    records = []

    class Recorder(FollowerProblem):
        def __init__(self, *args):
            super().__init__(*args)
            self.args = args

        def solve(self, *data):
            records.append((self.args, tuple(np.array(d, copy=True) if not isinstance(d, list) else
                                             [np.array(v, copy=True) for v in d] for d in data)))
            return super().solve(*data)

    original = problem_module.FollowerProblem
    problem_module.FollowerProblem = Recorder  # what the DMPC builder constructs for solver = "cvxpy"
    try:
        run("dmpc-paper", NO_DELAY, f"simulation.duration={(steps - 1) * T}", "controller.solver=cvxpy")
    finally:
        problem_module.FollowerProblem = original
    return records


@pytest.fixture(scope="module")
def paper_records():
    return paper_solves(8)


def test_fast_solver_agrees_with_the_reference_on_the_papers_first_steps(paper_records):
    assert len(paper_records) >= 30
    active = []
    for args, data in paper_records:
        fast = compare(args, data)
        active.append(fast.terminal_active)
    # Far from the slots, the terminal constraint (21f) is active (the multiplier path).
    assert all(active)


def random_case(rng, eps, n_nb):
    varsigma = rng.uniform(0.2, 0.9)
    v0 = rng.uniform(3.0, 6.0)
    x_des = np.vstack([v0 * T * np.arange(N + 1), np.full(N + 1, v0), np.zeros(N + 1)])
    x0 = x_des[:, 0] + np.array([rng.uniform(-2, 2), rng.uniform(-1.5, 1.5), rng.uniform(-1, 1)])
    x_own = x_des + rng.normal(scale=0.5, size=(3, N + 1))
    x_nb = [x_des + np.array([[5.0 * (k + 1)], [0], [0]]) + rng.normal(scale=0.5, size=(3, N + 1))
            for k in range(n_nb)]
    args = problem_args(varsigma, n_nb, eps)
    return args, (x0, x_des, np.zeros(N), x_own, x_nb)


@pytest.mark.parametrize("seed", range(12))
def test_fast_solver_agrees_with_the_reference_on_random_data(seed):
    rng = np.random.default_rng(seed)
    args, data = random_case(rng, eps=rng.choice([0.05, 0.3, 1.0]), n_nb=int(rng.integers(0, 3)))
    fast = compare(args, data)
    assert fast.status == "optimal"


@pytest.mark.parametrize("seed", range(4))
def test_a_large_terminal_set_is_inactive_and_the_qp_alone_solves_it(seed):
    rng = np.random.default_rng(200 + seed)
    args, data = random_case(rng, eps=50.0, n_nb=1)
    fast = compare(args, data)
    assert not fast.terminal_active and fast.solver == "daqp" and fast.mu == 0.0


@pytest.mark.parametrize("seed", range(6))
def test_a_small_terminal_set_is_active_and_met_exactly(seed):
    rng = np.random.default_rng(100 + seed)
    args, data = random_case(rng, eps=0.02, n_nb=1)
    fast = compare(args, data)
    assert fast.terminal_active and fast.mu > 0
    u, x = fast.solve(*data)
    e = x[:, N] - data[1][:, N]
    P, eps = args[2], args[12]
    assert abs(np.sqrt(e @ P @ e) - eps) <= 1e-8 * eps  # on the boundary (KKT: mu > 0)


def test_linearly_infeasible_data_returns_none_with_the_status():
    # The paper's start with the jerk bound per second: infeasible for both solvers.
    rng = np.random.default_rng(7)
    args, data = random_case(rng, eps=0.3, n_nb=0)
    args = args[:13] + (False,)
    x0 = data[0].copy()
    x0[2] = 5.9  # a = 5.9 m/s^2 and v near 8: the 0.3 m/s^2-per-step jerk bound cannot stop it
    x0[1] = 7.9
    data = (x0,) + data[1:]
    fast = compare(args, data)
    assert fast.status == "infeasible" and fast.solver == "daqp"
    assert fast.counts[("daqp", "infeasible")] == 1


def test_an_unreachable_terminal_set_is_infeasible_through_the_socp():
    # The linear constraints can be met, but x_des is 40 m ahead: the terminal set cannot be reached.
    rng = np.random.default_rng(3)
    args, data = random_case(rng, eps=0.3, n_nb=0)
    x0 = data[0] - np.array([40.0, 0.0, 0.0])
    data = (x0,) + data[1:]
    fast = compare(args, data)
    assert fast.status == "infeasible" and fast.solver == "clarabel" and fast.terminal_active
    assert fast.tolerances["clarabel"] is not None


def paper_run(solver: str, *sets: str):
    output, res, rec = run("dmpc-paper", NO_DELAY, f"controller.solver={solver}", *sets)
    return output.model.controller, res, rec


def test_the_simulation_gives_the_same_run_with_either_solver():
    ref_controller, ref, ref_rec = paper_run("cvxpy", "simulation.duration=1.4")
    fast_controller, fast, fast_rec = paper_run("fast", "simulation.duration=1.4")
    np.testing.assert_array_equal(fast_rec["dmpc_mode"], ref_rec["dmpc_mode"])
    np.testing.assert_allclose(fast.states[..., :3], ref.states[..., :3], atol=1e-5)
    np.testing.assert_allclose(fast.control, ref.control, atol=1e-4)
    assert fast_controller.solver == "fast" and ref_controller.solver == "cvxpy"
    solved = fast_rec["dmpc_mode"] == SOLVED
    assert np.isfinite(fast_rec["dmpc_cost"][solved]).all() and np.isnan(fast_rec["dmpc_cost"][~solved]).all()
    assert sum(fast_controller.outcomes.values()) == solved.sum()
    assert set(k[1] for k in fast_controller.outcomes) == {"optimal"}
    with pytest.raises(InputError) as err:
        load("dmpc-paper", ["controller.solver=osqp"])
    assert err.value.field == "controller.solver"


def test_the_strict_jerk_start_falls_back_with_either_solver():
    sets = ("simulation.duration=0.2", "controller.jerk_per_step=false")
    ref_controller, _, ref = paper_run("cvxpy", *sets)
    fast_controller, _, fast = paper_run("fast", *sets)
    kinds = ("dmpc_relaxed", "dmpc_shifted", "dmpc_terminal_law")
    assert [fast[k][-1, 0, 1:].sum() for k in kinds] == [ref[k][-1, 0, 1:].sum() for k in kinds]
    assert sum(fast[k][-1, 0, 1:].sum() for k in kinds) > 0
    np.testing.assert_array_equal(fast["dmpc_mode"], ref["dmpc_mode"])
    assert any(status == "infeasible" for _, status in fast_controller.outcomes)
