"""The nonlinear plant (1)-(6) under the linearizing throttle (7) in the DMPC loop."""

import numpy as np
import pytest
from scipy.linalg import expm

from platoonlab.control.dmpc.model import GRAVITY, DmpcVehicle
from platoonlab.control.dmpc.plant import NonlinearPlant
from platoonlab.control.dmpc.simulate import paper_example
from platoonlab.control.dmpc.terminal import terminal_ingredients

VARSIGMA = [0.5, 0.5, 0.6, 0.4, 0.2, 0.8]


def lag_zoh(varsigma, T):
    """Exact zero-order-hold discretization of the lag model (8)."""
    Ac = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / varsigma]])
    Bc = np.array([[0], [0], [1 / varsigma]])
    E = expm(np.block([[Ac, Bc], [np.zeros((1, 4))]]) * T)
    return E[:3, :3], E[:3, 3]


@pytest.mark.parametrize("seed", range(4))
def test_with_the_exact_mass_the_plant_is_the_lag_model(seed):
    rng = np.random.default_rng(seed)
    veh = DmpcVehicle(rng.uniform(0.2, 0.9), mass=rng.uniform(1000, 3000))
    plant = NonlinearPlant(veh, 0.1)
    Ad, Bd = lag_zoh(veh.varsigma, 0.1)
    x = np.array([0.0, rng.uniform(2, 25), rng.uniform(-3, 3)])
    for _ in range(20):
        u = rng.uniform(-5, 5)
        x_next = plant.step(x, u)
        np.testing.assert_allclose(x_next, Ad @ x + Bd * u, atol=1e-9)  # drag and rolling cancelled by (7)
        x = x_next
    wrong = NonlinearPlant(veh, 0.1, mass_error=0.2)
    assert np.abs(wrong.step(x, 2.0) - (Ad @ x + Bd * 2.0)).max() > 1e-3


def nonlinear(mass_error):
    return {i: NonlinearPlant(DmpcVehicle(VARSIGMA[i]), 0.1, mass_error) for i in range(1, 6)}


@pytest.fixture(scope="module")
def runs():
    return {"linear": paper_example(steps=200, jerk_per_step=True),
            "exact": paper_example(steps=200, jerk_per_step=True, plants=nonlinear(0.0)),
            "heavy": paper_example(steps=200, jerk_per_step=True, plants=nonlinear(0.2))}


def test_the_nonlinear_plant_with_the_exact_mass_follows_the_linear_model(runs):
    lin, nl = runs["linear"], runs["exact"]
    diff = np.abs(nl.states - lin.states).max(axis=(0, 1))
    # The transient differs by the forward-Euler discretization (10) of the controller's model
    # (measured 0.24 m, 0.26 m/s, 0.56 m/s^2, mostly follower 4 with varsigma = 0.2 = 2 T) ...
    assert diff[0] < 0.3 and diff[1] < 0.3 and diff[2] < 0.6
    # ... and both settle on the same desired trajectory.
    assert np.abs(nl.states[-1] - lin.states[-1]).max() < 1e-5
    assert nl.fallbacks == 0


def test_a_20_percent_mass_error_leaves_the_predicted_steady_offset(runs):
    heavy, exact = runs["heavy"], runs["exact"]
    assert np.abs(heavy.states - exact.states).max() > 0.1
    # (7) with m^ = 1.2 m gives a' = (1.2 u - a + 0.2 c_r g) / varsigma: at rest a = 0 needs
    # u = -0.2 c_r g / 1.2, which the terminal law u = K_p e_p produces at e_p = u / K_p.
    e_p = heavy.states[-1, 1:, 0] - heavy.desired[-1, 1:, 0]
    A_B = [DmpcVehicle(s).discrete(0.1) for s in VARSIGMA[1:]]
    K_p = np.array([terminal_ingredients(A, B, 4 * np.eye(3), np.array([[0.1]])).K[0, 0] for A, B in A_B])
    expected = -0.2 * 0.01 * GRAVITY / 1.2 / K_p
    np.testing.assert_allclose(e_p, expected, rtol=1e-3)
    assert np.abs(expected).min() > 3e-3  # 4-9 mm: far above the exact mass's ~1e-7 m
    assert np.abs(exact.states[-1, 1:, 0] - exact.desired[-1, 1:, 0]).max() < 1e-5
