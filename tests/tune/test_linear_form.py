"""The linear forms against the engine: the responses of (2) along a leader profile are the
simulated ones (fixed gains, a prescribed constant delay, no saturation reached)."""

import numpy as np
import pytest

from platoonlab.components import KernelController
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
from platoonlab.tune.families import family_of
from platoonlab.tune.objectives import LeaderProfile

DELAY = 'network={type="prescribed",delay={type="constant",value=%g}}'


def _compare(name, sets, tau, gap_of=None):
    loaded = load(name, sets + [DELAY % tau, "simulation.record_period=0.1"])
    model = build_model(loaded)
    result = simulate(model, run_keys(0, 1))
    profile = LeaderProfile(model)
    e, u = profile.signals(family_of(loaded, model).form(family_of(loaded, model).initial()), tau)
    k = np.round(result.time / profile.dt).astype(int)
    pos = result.states[:, 0, :, 0]
    form = family_of(loaded, model).form(family_of(loaded, model).initial())
    if form.headway is None:
        simulated_gap_change = (pos[:, :-1] - pos[:, 1:]) - (pos[0, :-1] - pos[0, 1:])  # (R, N-1)
    else:  # a speed-dependent desired gap: the form's e is the engine's spacing error
        simulated_gap_change = result.spacing_error[:, 0] - result.spacing_error[0, 0]
    linear = e[:, k].T
    scale = np.abs(simulated_gap_change).max()
    return np.abs(simulated_gap_change - linear).max() / scale, scale, u[:, k].T, result.states[:, 0, 1:, 3]


def test_consensus_form_predicts_the_engine_along_the_trapezoid():
    err, scale, _, _ = _compare("lpf-trapezoid", ["controller.type=linear-consensus", "controller.zeta=[0,0,0]"], 0.15)
    assert scale > 0.5 and err < 0.01


def test_cacc_form_predicts_the_engine_along_the_sinusoid():
    """At dt = 1 ms (at the scenario's 10 ms the engine's discrete loop, a command one step old
    in the beacons, is 5 % off the continuous one)."""
    err, scale, u_lin, u_sim = _compare("cacc-sinusoid", ["simulation.integrator=zoh", "simulation.dt=0.001"], 0.2)
    assert scale > 0.5 and err < 0.01
    # the commands too (u-max uses them), after the start: the leader's command jumps at t = 0 and
    # the prediction, band-limited to pi / 0.1 s, rings around a jump
    assert np.abs(u_lin - u_sim)[50:].max() < 0.05 * np.abs(u_sim).max()


def test_idm_linear_form_predicts_a_small_manoeuvre():
    """The IDM's linearization (examples/platoonlab-examples) behind a small speed step from 20 m/s,
    0.1 s beacons' delay: the residual is the law's curvature, smaller for a smaller step."""
    name = "examples/platoonlab-examples/scenarios/idm-trapezoid.toml"

    def residual(step):
        sets = [f"leader.v_cruise={20 + step}", f"leader.accel={step}", f"leader.decel={step}",
                "leader.cruise_time=10.0"]
        err, scale, _, _ = _compare(name, sets, 0.1)
        assert scale > step  # the gaps do move
        return err

    big, small = residual(0.3), residual(0.1)
    assert small < 0.04 and small < 0.6 * big


def test_a_component_without_the_hook_has_no_linear_form():
    assert KernelController.linear_form(object.__new__(KernelController), 20.0) is None


SMALL = ["simulation.integrator=zoh", "simulation.dt=0.001", "leader.amplitude=0.5"]  # +-0.31 m/s^2: no limit


def test_acc_form_predicts_the_engine_where_the_gap_law_applies():
    """The leader's 0.1 Hz swing cut to +-0.5 m/s: the cruise-control override (a min, outside the
    form) never applies, the radar law alone does (at the built-in's +-2.8 m/s it does: 25 % off)."""
    err, scale, u_lin, u_sim = _compare("acc-sinusoid", SMALL, 0.1)
    assert scale > 0.2 and err < 0.01  # its spacing error gap - (2 + h v): 0.24 m, 0.2 % off
    assert np.abs(u_lin - u_sim)[50:].max() < 0.01 * np.abs(u_sim).max()


def test_ploeg_form_with_its_state_predicts_the_engine():
    """PLOEG's h u' + u = ... (its state as (h s + 1) on the plant), the predecessor's acceleration
    0.2 s old: the engine's responses within 1 % (0.1 % measured)."""
    err, scale, u_lin, u_sim = _compare("ploeg-sinusoid", SMALL, 0.2)
    assert scale > 0.2 and err < 0.01
    assert np.abs(u_lin - u_sim)[50:].max() < 0.02 * np.abs(u_sim).max()


def test_ploeg_acc_flatbed_consensus_are_internally_stable_at_every_delay():
    """Their characteristic polynomials d_i have no delayed term (the beacons carry only the
    neighbours' motion, into n_i and m_i): the exact margin is infinite, string stability is
    what the delay decides."""
    from platoonlab.analysis.cascade import delay_margin

    for name in ("ploeg-sinusoid", "acc-sinusoid", "flatbed-sinusoid", "consensus-sinusoid"):
        loaded = load(name)
        family = family_of(loaded, build_model(loaded))
        form = family.form(family.initial())
        assert not any(np.any(form.polynomials(i, 0.3)[1].coef) for i in range(1, form.n))  # d1 = 0
        assert delay_margin(form)["value"] == float("inf")


def test_flatbed_form_predicts_the_engine():
    err, scale, u_lin, u_sim = _compare("flatbed-sinusoid", SMALL, 0.2)
    assert scale > 0.1 and err < 0.01  # 0.06 % measured
    assert np.abs(u_lin - u_sim)[50:].max() < 0.01 * np.abs(u_sim).max()


def _gap_changes(name, sets, tau):
    loaded = load(name, sets + [DELAY % tau, "simulation.record_period=0.1"])
    model = build_model(loaded)
    result = simulate(model, run_keys(0, 1))
    return loaded, model, result.time, result.spacing_error[:, 0] - result.spacing_error[0, 0]


def test_consensus_form_with_its_age_prediction_predicts_the_engine():
    """PLEXE's CONSENSUS predicts each neighbour over its beacon's age, x_j + (tau + dt) v_j: the
    form's coefficients depend on the delay ((2a)). Every link 0.2 s old along a small sinusoid:
    the engine's gap changes within 1 % (0.09 % measured) of the form's at tau, while the form
    without the age term is 13 % off. The engine's history before t = 0 is the initial state
    standing still (the prediction over the age then overshoots by v tau): that transient, the
    same without the sinusoid, is subtracted (the loop is linear)."""
    from dataclasses import replace

    tau = 0.2
    loaded, model, time, moving = _gap_changes("consensus-sinusoid", SMALL, tau)
    _, _, _, still = _gap_changes("consensus-sinusoid", SMALL + ["leader.amplitude=0.0"], tau)
    response = moving - still
    profile = LeaderProfile(model)
    family = family_of(loaded, model)
    form = family.form(family.initial())
    k = np.round(time / profile.dt).astype(int)
    scale = np.abs(response).max()

    def error(f):
        return np.abs(response - profile.signals(f, tau)[0][:, k].T).max() / scale

    assert form.age_dependent and scale > 0.3
    assert error(form) < 0.01
    assert error(replace(form, front_age=None, leader_age=None)) > 0.05


def test_consensus_form_holds_at_a_delay_near_its_string_margin():
    """Every link 3 s old (the string margin is 3.0145 s): around a standing equilibrium on the
    linear plant (the form does not depend on the speed; at 27.8 m/s the start's prediction is
    83 m off and vehicles swap places in |P_i - P_j|, outside the form) the engine's spacing
    errors are within 1 % of the form's (0.13 % measured)."""
    tau = 3.0
    sets = ["simulation.integrator=zoh-linear", "simulation.dt=0.001", "leader.amplitude=0.5", "leader.mean=0.0"]
    loaded, model, time, moving = _gap_changes("consensus-sinusoid", sets, tau)
    _, _, _, still = _gap_changes("consensus-sinusoid", sets + ["leader.amplitude=0.0"], tau)
    assert np.abs(still).max() == 0.0  # standing: no start-up transient
    profile = LeaderProfile(model)
    family = family_of(loaded, model)
    k = np.round(time / profile.dt).astype(int)
    linear = profile.signals(family.form(family.initial()), tau)[0][:, k].T
    assert np.abs(moving).max() > 1.0 and np.abs(moving - linear).max() < 0.01 * np.abs(moving).max()


def test_consensus_string_gain_closed_forms():
    """L-P-F: G_i(0) = K_n / (K_n + K_l) for i >= 2 (the leader link's share of the position term),
    whatever the delay. P-F (deg 1, w = K/1000, B = b/1000): near w = 0,
    |d|^2 - |n|^2 = w^2 [(B + w dt)^2 - (B + w (dt + tau - h))^2 - 2 w] + O(w^4), so the low
    frequencies lose string stability at tau_lf = h - dt + (sqrt((B + w dt)^2 - 2 w) - B) / w."""
    from platoonlab.analysis.cascade import _gain

    loaded = load("consensus-sinusoid")
    model = build_model(loaded)
    family = family_of(loaded, model)
    form = family.form(family.initial())
    for tau in (0.0, 0.3, 1.0):
        assert _gain(*form.polynomials(3, tau), tau, np.array([0.0]))[0] == pytest.approx(860 / 940, rel=1e-12)
    loaded = load("consensus-sinusoid", ["topology.type=pf"])
    model = build_model(loaded)
    family = family_of(loaded, model)
    form = family.form(family.initial())
    B, w, dt, h = 1.8, 0.86, float(model.controller.dt), 0.8
    tau_lf = h - dt + (np.sqrt((B + w * dt) ** 2 - 2 * w) - B) / w
    low = np.array([1e-3])
    assert _gain(*form.polynomials(3, tau_lf - 0.01), tau_lf - 0.01, low)[0] < 1.0
    assert _gain(*form.polynomials(3, tau_lf + 0.01), tau_lf + 0.01, low)[0] > 1.0
