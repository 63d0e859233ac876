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
    simulated_gap_change = (pos[:, :-1] - pos[:, 1:]) - (pos[0, :-1] - pos[0, 1:])  # (R, N-1)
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
    assert scale > 0.5 and err < 0.01
    assert np.abs(u_lin - u_sim)[50:].max() < 0.01 * np.abs(u_sim).max()


def test_ploeg_form_with_its_state_predicts_the_engine():
    """PLOEG's h u' + u = ... (its state as (h s + 1) on the plant), the predecessor's acceleration
    0.2 s old: the engine's responses within 1 % (0.1 % measured)."""
    err, scale, u_lin, u_sim = _compare("ploeg-sinusoid", SMALL, 0.2)
    assert scale > 0.2 and err < 0.01
    assert np.abs(u_lin - u_sim)[50:].max() < 0.02 * np.abs(u_sim).max()


def test_ploeg_and_acc_are_internally_stable_at_every_delay_and_consensus_is_refused():
    """Their characteristic polynomials d_i have no delayed term (the beacon carries only the
    predecessor's acceleration, into n_i): the exact margin is infinite, string stability is
    what the delay decides. PLEXE's CONSENSUS is refused with its reason."""
    from platoonlab.core.errors import InputError
    from platoonlab.tune.exact import delay_margin

    for name in ("ploeg-sinusoid", "acc-sinusoid"):
        loaded = load(name)
        family = family_of(loaded, build_model(loaded))
        form = family.form(family.initial())
        assert not any(np.any(form.polynomials(i)[1].coef) for i in range(1, form.n))  # d1 = 0
        assert delay_margin(form)["value"] == float("inf")
    loaded = load("consensus-sinusoid")
    with pytest.raises(InputError, match="depend on the delay"):
        family_of(loaded, build_model(loaded))
