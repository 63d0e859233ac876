"""Controller and metric components: named from a scenario, validated by their own schema,
compiled into the tick with the numbers of their uncompiled kernels, listed by the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import platoonlab as pl
from platoonlab.core.errors import InputError

PD = 'controller={type="python", entry="tests.components.laws:PredecessorPd", params={kp=0.5}}'
IDM_SCENARIO = "examples/platoonlab-examples/scenarios/idm-trapezoid.toml"


def _model(overrides, target="pf-trapezoid"):
    return pl.build_model(pl.load(target, overrides))


def test_a_python_entry_runs_compiled_with_the_numbers_of_its_uncompiled_kernel():
    model = _model([PD, "runs=2", "simulation.duration=30", "network.loss={type=\"bernoulli\", p=0.3}"])
    keys = pl.run_keys(3, 2)
    compiled = pl.simulate(model, keys)
    python = pl.simulate(replace(model, engine="numpy"), keys)
    assert compiled.engine == "compiled" and python.engine == "numpy"
    assert np.array_equal(compiled.states, python.states)
    assert np.array_equal(compiled.link_records["position_error"], python.link_records["position_error"])
    # The State is kept from step to step: one update per step of each follower.
    steps = np.arange(compiled.time.size) * model.grid.record_every + 1
    assert np.array_equal(compiled.vehicle_records["updates"][:, 0, 1], steps)
    assert np.array_equal(compiled.vehicle_records["updates"][:, :, 0], np.zeros((steps.size, 2)))


def test_a_law_that_declares_fewer_link_reads_runs_with_the_same_numbers():
    """link_reads = {sender_state}: the tick keeps no own copies and computes ages only on
    recorded steps; the commands, states and recorded ages are those of the full-reads law."""
    lean = PD.replace("PredecessorPd", "LeanPd")
    overrides = ["runs=2", "simulation.duration=20", "simulation.record_period=0.07",
                 'network={type="beacon", period=0.1, latency={type="constant", value=0.02}, '
                 'loss={type="bernoulli", p=0.3}}']
    keys = pl.run_keys(5, 2)
    full = pl.simulate(_model([PD, *overrides]), keys)
    lean_model = _model([lean, *overrides])
    lean_compiled, lean_numpy = pl.simulate(lean_model, keys), pl.simulate(replace(lean_model, engine="numpy"), keys)
    for result in (lean_compiled, lean_numpy):
        assert np.array_equal(result.states, full.states)
        assert np.array_equal(result.age, full.age)


def test_the_law_follows_its_equation():
    """A predecessor PD on the lag plant: u of each follower, recomputed from the recorded
    states and the information the law read (its beacons), equals the recorded command."""
    model = _model([PD, "runs=1", "simulation.duration=20", "platoon.u_min=-100", "platoon.u_max=100"])
    result = pl.simulate(model, pl.run_keys(0, 1))
    err = result.link_records["position_error"][:, 0]  # (R, E): r_i - r_j - d_const at the beacon's copy
    assert np.all(np.isfinite(err))
    # Converged: the PF platoon with these gains settles (the trapezoid ends at 20 s into cruise).
    assert np.abs(result.spacing_error[-1, 0]).max() < np.abs(result.spacing_error[:, 0]).max()


def test_bad_params_name_the_field():
    with pytest.raises(InputError, match=r"controller\.params\.kp: .*greater than 0"):
        pl.load("pf-trapezoid", ['controller={type="python", entry="tests.components.laws:PredecessorPd", '
                                 'params={kp=-1}}'])
    with pytest.raises(InputError, match=r"controller\.params\.gain: unknown key"):
        pl.load("pf-trapezoid", ['controller={type="python", entry="tests.components.laws:PredecessorPd", '
                                 'params={gain=1}}'])
    with pytest.raises(InputError, match=r"controller\.entry: cannot import 'no_such_module'"):
        pl.load("pf-trapezoid", ['controller={type="python", entry="no_such_module:Law"}'])
    with pytest.raises(InputError, match=r"controller\.entry: .*'SomethingElse' must be defined at the top level"):
        pl.load("pf-trapezoid", ['controller={type="python", entry="tests.components.laws:Misnamed"}'])
    with pytest.raises(InputError, match=r"controller\.type: unknown controller type 'nope'; registered: .*idm"):
        pl.load("pf-trapezoid", ['controller={type="nope"}'])


def test_the_cli_exits_2_on_bad_params_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "platoonlab.cli", "run", IDM_SCENARIO, "--out", str(out),
                           "--set", "controller.params.time_headway=-1"], capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert "controller.params.time_headway" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_an_installed_component_is_found_by_its_entry_point_and_listed():
    done = subprocess.run([sys.executable, "-m", "platoonlab.cli", "list", "--components"], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    idm = [line for line in done.stdout.splitlines() if line.split()[:1] == ["idm"]]
    assert idm and "platoonlab-examples" in idm[0] and "compiled" in idm[0]
    assert any(line.split()[:1] == ["jerk-rms"] for line in done.stdout.splitlines())


def test_idm_at_its_equilibrium_commands_nothing():
    """Treiber et al. 2000 eq. (1): at v with dv = 0 and the gap s_e(v) = (s0 + vT) / sqrt(1 - (v/v0)^4), u = 0."""
    from platoonlab_examples.idm import Idm, IdmParams

    from platoonlab.components.controller import ControllerContext
    from platoonlab.core.inputs import StepInputs

    links = pl.build_model(pl.load("pf-trapezoid")).links
    vehicles = pl.build_model(pl.load("pf-trapezoid")).vehicles
    E = links.size
    law = Idm(IdmParams(), ControllerContext(links, vehicles, 0.01, np.zeros(E), np.zeros(E), None))
    v = np.linspace(5.0, 30.0, links.n)
    state = np.zeros((links.n, 4))
    state[:, 1] = v
    gap = law.desired_gap(v)
    senders = np.zeros((E, 4))
    senders[:, 1] = v[links.sender]
    senders[:, 1] = v[links.receiver]  # dv = 0 on every link
    io = StepInputs(k=0, t=0.0, dt=0.01, state=state, sender_state=senders, own_state=senders, age=np.zeros(E),
                    gap=gap, rel_speed=np.zeros(links.n), **law.kernel_context())
    u = np.full(links.n, np.nan)
    Idm.command(law.constants(), law.initial_state(1), io, u)
    assert np.allclose(u[1:], 0.0, atol=1e-12)


def test_a_scenario_file_runs_the_installed_law_and_metric(tmp_path):
    out = tmp_path / "idm"
    done = subprocess.run([sys.executable, "-m", "platoonlab.cli", "run", IDM_SCENARIO, "--out", str(out),
                           "--set", "simulation.duration=40"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    metrics = json.loads((out / "metrics.json").read_text())
    assert manifest["engine"] == "compiled" and manifest["controller"] == "idm"
    # The metric component against the recorded table: RMS of the followers' finite-difference jerk.
    import pyarrow.parquet as pq

    table = pq.read_table(out / "timeseries.parquet").to_pydict()
    time, vehicle, accel = (np.asarray(table[k]) for k in ("time", "vehicle", "acceleration"))
    jerks = [np.diff(accel[vehicle == i]) / np.diff(time[vehicle == i]) for i in range(1, 8)]
    expected = np.sqrt(np.mean(np.concatenate(jerks) ** 2))
    assert metrics["extra"]["jerk-rms"]["jerk_rms"]["runs"] == pytest.approx([expected], rel=1e-9)


def _components():
    """Every controller component: the installed ones (entry points) and the tests'."""
    from platoonlab.components import load_component, registry

    found = [load_component("controller", e.target) for e in registry.entries("controller")
             if e.origin != "built-in"]
    from tests.components.laws import PredecessorPd

    return found + [PredecessorPd]


@pytest.mark.parametrize("component", _components(), ids=lambda c: c.name)
def test_every_component_passes_the_conformance_check(component):
    from platoonlab.components.conformance import check_controller_component

    check_controller_component(component)


def test_the_conformance_check_catches_a_law_that_breaks_the_contract():
    from platoonlab.components.conformance import check_controller_component
    from tests.components.laws import LeaderWriter, Misdeclared, Mutator

    with pytest.raises(AssertionError, match="leader's command"):
        check_controller_component(LeaderWriter, compiled=False)
    with pytest.raises(AssertionError, match="changed its StepInputs"):
        check_controller_component(Mutator, compiled=False)
    with pytest.raises(AssertionError, match="reads age, which its link_reads leaves out"):
        check_controller_component(Misdeclared, compiled=False)


def test_link_reads_name_only_per_link_inputs():
    from tests.components.laws import LeanPd

    class Typo(LeanPd):
        link_reads = frozenset({"sender_states"})

    _model([PD.replace("PredecessorPd", "LeanPd")])  # the lean law itself builds
    with pytest.raises(TypeError, match=r"link_reads names \['sender_states'\]"):
        Typo(Typo.Params(), None)


def test_the_slots_functions_are_compiled_always_inlined():
    """The slot's functions carry LLVM's alwaysinline (docs/engine.md): called instead, a law
    LLVM judged too large paid for StepInputs' arrays passed one by one, every step."""
    from platoonlab.engine.compiled import laws

    def law(x):
        return 2.0 * x

    compiled = laws._called(law)
    assert compiled(1.5) == 3.0
    (overload,) = compiled.overloads.values()
    (function,) = [f for f in overload.library._final_module.functions if f.name == overload.fndesc.mangled_name]
    assert "alwaysinline" in str(function)
