"""The compiled tick as an engine: batches, threads, fallbacks, and the records it keeps."""

import sys
import warnings
from dataclasses import replace

import numpy as np
import pytest

from platoonlab.control.adaptive_sync import AdaptiveSync
from platoonlab.engine import compiled
from platoonlab.engine import simulate, simulate_numpy
from platoonlab.core.rng import RunKey, run_keys
from platoonlab.network.prescribed import PrescribedDelays
from tests.engine.agreement import assert_engines_agree
from tests.helpers import model_of, scenario

RANDOM = {"network.loss": {"type": "gilbert-elliott", "p": 0.1, "r": 0.3, "loss_good": 0.05},
          "network.latency": {"type": "uniform", "low": 0.0, "high": 0.2},
          "platoon.initial": {"position_error": [1.0, 0.0, -1.0]}, "simulation.duration": 15.0,
          "attacks": [{"type": "falsification", "targets": [2], "start": 3.0, "offset": 1.0, "noise_std": 0.5},
                      {"type": "burst", "start": 5.0, "low": 0.3, "high": 0.6}]}


def test_a_compiled_batch_equals_its_runs_one_by_one_bit_for_bit():
    data = scenario(runs=4, **RANDOM)
    model = model_of(data)
    batch = compiled.simulate(model, run_keys(data["seed"], 4))
    assert not np.array_equal(batch.position[:, 0], batch.position[:, 1])  # the replicas differ
    for b in range(4):
        single = compiled.simulate(model, [RunKey(data["seed"], b)])
        np.testing.assert_array_equal(single.states[:, 0], batch.states[:, b])
        np.testing.assert_array_equal(single.age[:, 0], batch.age[:, b])
        np.testing.assert_array_equal(single.gains[:, 0], batch.gains[:, b])


def test_the_thread_count_changes_no_number():
    data = scenario(runs=5, **RANDOM)
    model, keys = model_of(data), run_keys(data["seed"], 5)
    one = compiled.simulate(model, keys, threads=1)
    for threads in (2, 3):
        many = compiled.simulate(model, keys, threads=threads)
        np.testing.assert_array_equal(one.states, many.states)
        np.testing.assert_array_equal(one.age, many.age)
        np.testing.assert_array_equal(one.gains, many.gains)


def test_short_planning_blocks_change_no_number(monkeypatch):
    # Blocks of one beacon period: the channel's and the attacks' draws cross many block
    # (and random-stream chunk) boundaries.
    from platoonlab.engine.compiled import plan

    data = scenario(runs=2, **RANDOM)
    model, keys = model_of(data), run_keys(data["seed"], 2)
    whole = compiled.simulate(model, keys)
    monkeypatch.setattr(plan, "BLOCK_BYTES", 1)
    short = compiled.simulate(model, keys)
    np.testing.assert_array_equal(whole.states, short.states)
    np.testing.assert_array_equal(whole.age, short.age)


def test_the_adaptive_sums_clipped_in_registers_equal_the_sums_by_receiver_index(monkeypatch):
    # Under the ZOH plant the adaptive law clips each follower's sum as it leaves its
    # register (adaptive_kernels.link_runs: links in runs of one receiver); other link orders add
    # into u by receiver index and clip after. Same numbers, commands at both bounds too.
    from platoonlab.control import adaptive_kernels

    data = scenario(runs=2, **RANDOM, **{"platoon.u_min": -1.0, "platoon.u_max": 0.5})
    model, keys = model_of(data), run_keys(data["seed"], 2)
    in_registers = compiled.simulate(model, keys)
    u = in_registers.states[..., 1:, 3]  # the followers' applied commands
    assert (u == 0.5).any() and (u == -1.0).any()
    monkeypatch.setattr(adaptive_kernels, "link_runs", lambda receiver, n_vehicles: np.zeros(0, np.bool_))
    by_index = compiled.simulate(model, keys)
    np.testing.assert_array_equal(in_registers.states, by_index.states)
    np.testing.assert_array_equal(in_registers.gains, by_index.gains)
    assert_engines_agree(in_registers, simulate_numpy(model, keys))


def test_link_runs_only_where_every_follower_has_a_run_of_links():
    from platoonlab.control.adaptive_kernels import link_runs

    np.testing.assert_array_equal(link_runs(np.array([1, 2, 2, 3, 3]), 4), [False, False, True, False, True])
    assert link_runs(np.array([2, 1, 3]), 4).size == 0  # out of receiver order
    assert link_runs(np.array([1, 3, 3]), 4).size == 0  # vehicle 2 without a link


def test_the_default_engine_is_compiled_and_numpy_is_selectable():
    assert simulate(model_of(scenario()), run_keys(0, 1)).engine == "compiled"
    data = scenario(**{"simulation.engine": "numpy"})
    assert simulate(model_of(data), run_keys(0, 1)).engine == "numpy"


class DampedFollower:
    """A user's controller in plain Python: no compiled kernel exists for it."""

    linear, needs_radar, link_records = True, False, ()

    def init(self, n_runs):
        return None

    def step(self, view, sensors, state):
        u = -0.5 * (sensors.own[..., 1] - 20.0)
        u[:, 0] = 0.0
        return u, None


def test_a_controller_without_a_kernel_runs_on_the_numpy_loop():
    model = replace(model_of(scenario()), controller=DampedFollower())
    result = simulate(model, run_keys(0, 1))
    assert result.engine == "numpy"
    assert abs(result.speed[-1, 0, 1] - 20.0) < 0.1


def test_a_subclass_of_a_compiled_controller_is_not_taken_for_it():
    class Louder(AdaptiveSync):
        def step(self, view, sensors, state):
            u, state = super().step(view, sensors, state)
            return 2.0 * u, state

    base = model_of(scenario())
    c = base.controller
    louder = Louder(c.links, c.d_const, c.d_speed, c.initial_gains, c.zeta_dt[:, 0, :] / base.grid.dt, base.grid.dt)
    result = simulate(replace(base, controller=louder), run_keys(0, 1))
    assert result.engine == "numpy"


def test_without_numba_the_numpy_loop_runs_with_a_warning(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba -> ImportError
    from platoonlab.core import jitable

    monkeypatch.setattr(jitable, "_checked", False)
    monkeypatch.setattr(jitable, "_numba_missing", None)
    with pytest.warns(RuntimeWarning, match="numba is not available"):
        result = simulate(model_of(scenario()), run_keys(0, 1))
    assert result.engine == "numpy"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once, not at every run
        assert simulate(model_of(scenario()), run_keys(0, 1)).engine == "numpy"


def test_many_collisions_are_all_reported_as_the_reference_reports_them(monkeypatch):
    # Followers 0.3 m apart, their actuators spoofed +2 then -2 m/s^2 every 4 s: contact
    # begins and ends every cycle. With room for 4 onsets per run the kernel stops and is
    # resumed many times to hand them over (and the numpy loop drains its buffers as often).
    from platoonlab.core import collisions

    monkeypatch.setattr(collisions, "COLLISION_BUFFER", 4)
    spoof = {"type": "spoofing", "targets": [1, 2], "period": 4.0, "duration": 2.0}
    data = scenario(runs=2, **{"platoon.followers": 2, "spacing.distance": 0.3, "simulation.duration": 60.0,
                               "network.latency": {"type": "constant", "value": 0.0},
                               "controller": {"type": "linear-consensus", "gains": [1.0, 2.0, 0.5], "zeta": [0, 0, 0]},
                               "attacks": [{**spoof, "offset": 2.0}, {**spoof, "offset": -2.0, "start": 2.0}]})
    model, keys = model_of(data), run_keys(0, 2)
    fast, reference = compiled.simulate(model, keys), simulate_numpy(model, keys)
    assert len(reference.collisions) > 5 * 4
    assert_engines_agree(fast, reference)


@pytest.mark.parametrize("delay", [0.0, 0.03, 0.033])
def test_constant_prescribed_delays_held_as_one_row_agree_with_the_reference(delay):
    # Whole steps take the kernel's copy from history, a fraction of a step its interpolation,
    # both from the table's single row (network/prescribed.py: ``constant``).
    data = scenario(runs=2, **{"network": {"type": "prescribed", "delay": {"type": "constant", "value": delay}},
                               "simulation.duration": 10.0})
    model, keys = model_of(data), run_keys(3, 2)
    assert model.network.laws and PrescribedDelays(model.network.laws, model.links, keys, 0.01, 10).constant
    fast, reference = compiled.simulate(model, keys), simulate_numpy(model, keys)
    assert_engines_agree(fast, reference)
    assert np.allclose(fast.age[1:], delay)


@pytest.mark.parametrize("mitigation", [True, False])
def test_the_predictive_detector_runs_compiled_and_agrees_with_the_numpy_loop_under_attacks(mitigation):
    # Its update is one piece of code run by both engines (control/predictive_kernels.py):
    # this holds the rest together, the state's layout, the order of law and detector,
    # and re-admission after the falsification stops (with mitigation on).
    from platoonlab.scenario.build import build_model
    from platoonlab.scenario.load import load

    loaded = load("resilient-falsification-v4-lpf", [
        "runs=3", "simulation.duration=20",
        'attacks=[{type="falsification",targets=[4],field="position",offset=5.0,start=5.0,stop=9.0},'
        '{type="spoofing",targets=[2],offset=3.0,start=12.0}]',
        "controller.detector=predictive", "controller.predictive.readmit_after=1.0",
        f"controller.mitigation={str(mitigation).lower()}"])
    model = build_model(loaded)
    assert compiled.can_run(model)
    keys = run_keys(loaded.scenario.seed, 3)
    fast, reference = compiled.simulate(model, keys), simulate_numpy(model, keys)
    assert fast.engine == "compiled" and reference.engine == "numpy"
    flagged = reference.link_records["flagged"] > 0.5
    e4, e2 = model.links.index(5, 4), model.links.index(3, 2)
    assert flagged[:, :, e4].any() and flagged[:, :, e2].any()  # both attacks were flagged ...
    assert not flagged[reference.time > 11.5, :, e4].any()  # ... and the stopped lie re-admitted
    assert_engines_agree(fast, reference)


PREDICTIVE_WITHOUT_NUMBA = """
import sys, warnings
sys.modules["numba"] = None  # import numba -> ImportError
warnings.simplefilter("ignore")  # the warning that the numpy loop runs
import numpy as np
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load
loaded = load("resilient-falsification-v4-lpf", sys.argv[2:])
result = simulate(build_model(loaded), run_keys(loaded.scenario.seed, loaded.scenario.runs))
assert result.engine == "numpy"
np.savez(sys.argv[1], states=result.states, flagged=result.link_records["flagged"],
         epsilon=result.link_records["epsilon"])
"""


def test_without_numba_the_predictive_detector_runs_as_python_with_the_same_numbers(tmp_path):
    import subprocess

    from platoonlab.scenario.build import build_model
    from platoonlab.scenario.load import load

    overrides = ["runs=2", "simulation.duration=12", "attacks.0.start=5.0", "controller.detector=predictive"]
    out = tmp_path / "python.npz"
    subprocess.run([sys.executable, "-c", PREDICTIVE_WITHOUT_NUMBA, str(out), *overrides], check=True)
    loaded = load("resilient-falsification-v4-lpf", overrides)
    fast = compiled.simulate(build_model(loaded), run_keys(loaded.scenario.seed, 2))
    python = np.load(out)
    assert python["flagged"].any()  # the falsification was flagged: the detector's branches ran
    np.testing.assert_array_equal(python["states"], fast.states)
    np.testing.assert_array_equal(python["flagged"], fast.link_records["flagged"])
    np.testing.assert_array_equal(python["epsilon"], fast.link_records["epsilon"])
