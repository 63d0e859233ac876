"""The nonlinear vehicle (Yan 2020, eqs. 1-7) as the platoon's dynamics (integrator rk4),
under the DMPC."""

import numpy as np
import pytest
from scipy.linalg import expm

from platoonlab.control.dmpc.model import DmpcVehicle
from platoonlab.control.dmpc.terminal import terminal_ingredients
from platoonlab.vehicles.nonlinear import GRAVITY, BodyParams, NonlinearLongitudinal
from tests.dmpc.helpers import NO_DELAY, errors, run

VARSIGMA = [0.5, 0.5, 0.6, 0.4, 0.2, 0.8]
RK4 = "simulation.integrator=rk4"


def lag_zoh(varsigma, T):
    """Exact zero-order-hold discretization of the lag model (8)."""
    Ac = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / varsigma]])
    Bc = np.array([[0], [0], [1 / varsigma]])
    E = expm(np.block([[Ac, Bc], [np.zeros((1, 4))]]) * T)
    return E[:3, :3], E[:3, 3]


def plant(varsigma, mass, mass_error=0.0):
    one = lambda x: np.array([x], dtype=float)  # noqa: E731
    body = BodyParams(one(mass), one(2.2), one(0.35), one(0.01), one(mass_error))
    return NonlinearLongitudinal(one(varsigma), body, 0.1, one(-np.inf), one(np.inf))


@pytest.mark.parametrize("seed", range(4))
def test_with_the_exact_mass_the_plant_is_the_lag_model(seed):
    rng = np.random.default_rng(seed)
    varsigma, mass = rng.uniform(0.2, 0.9), rng.uniform(1000, 3000)
    exact, wrong = plant(varsigma, mass), plant(varsigma, mass, 0.2)
    Ad, Bd = lag_zoh(varsigma, 0.1)
    x = np.array([0.0, rng.uniform(2, 25), rng.uniform(-3, 3)])
    for _ in range(20):
        u = rng.uniform(-5, 5)
        x_next = exact.step(np.r_[x, u][None, None])[0, 0]
        np.testing.assert_allclose(x_next, Ad @ x + Bd * u, atol=1e-9)  # drag and rolling cancelled by (7)
        x = x_next
    assert np.abs(wrong.step(np.r_[x, 2.0][None, None])[0, 0] - (Ad @ x + Bd * 2.0)).max() > 1e-3


@pytest.fixture(scope="module")
def runs():
    heavy = 'platoon.dynamics={ type = "nonlinear", mass_error = [0.0, 0.2, 0.2, 0.2, 0.2, 0.2] }'
    return {"linear": run("dmpc-paper", NO_DELAY)[1],
            "exact": run("dmpc-paper", NO_DELAY, RK4, 'platoon.dynamics={ type = "nonlinear" }'),
            "heavy": run("dmpc-paper", NO_DELAY, RK4, heavy)[1]}


def test_the_nonlinear_plant_with_the_exact_mass_follows_the_linear_model(runs):
    lin, (output, nl, rec) = runs["linear"], runs["exact"]
    diff = np.abs(nl.states[..., :3] - lin.states[..., :3]).max(axis=(0, 1, 2))
    # The transient differs by the forward-Euler discretization (10) of the controller's model
    # (largest for follower 4 with varsigma = 0.2 = 2 T) ...
    assert diff[0] < 0.3 and diff[1] < 0.3 and diff[2] < 0.6 and diff.max() > 1e-3
    # ... and both settle on the same desired trajectory.
    assert np.abs(nl.states[-1, ..., :3] - lin.states[-1, ..., :3]).max() < 1e-5
    assert sum(rec[k][-1, 0, 1:].sum() for k in ("dmpc_relaxed", "dmpc_shifted", "dmpc_terminal_law")) == 0


def test_a_20_percent_mass_error_leaves_the_predicted_steady_offset(runs):
    heavy, exact = runs["heavy"], runs["exact"][1]
    assert np.abs(heavy.states - exact.states).max() > 0.1
    # (7) with m^ = 1.2 m gives a' = (1.2 u - a + 0.2 c_r g) / varsigma: at rest a = 0 needs
    # u = -0.2 c_r g / 1.2, which the terminal law u = K_p e_p produces at e_p = u / K_p
    # (the leader keeps the exact mass: its plan, hence u_des, stays at 0).
    e_p = errors(heavy)[-1, :, 0]
    A_B = [DmpcVehicle(s).discrete(0.1) for s in VARSIGMA[1:]]
    K_p = np.array([terminal_ingredients(A, B, 4 * np.eye(3), np.array([[0.1]])).K[0, 0] for A, B in A_B])
    expected = -0.2 * 0.01 * GRAVITY / 1.2 / K_p
    np.testing.assert_allclose(e_p, expected, rtol=1e-3)
    assert np.abs(expected).min() > 3e-3  # 4-9 mm: far above the exact mass's ~1e-7 m
    assert np.abs(errors(exact)[-1, :, 0]).max() < 1e-5
