"""The compiled tick and the numpy loop agree on every built-in platoon scenario; the
scenarios without a compiled kernel (the DMPC controller) run on the numpy loop."""

import numpy as np
import pytest

from platoonlab.engine import compiled
from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import library_names, load
from tests.engine.agreement import assert_engines_agree, both_engines

HORIZON = 100.0  # [s]: the WLTC scenarios (1800 s) are compared over their first 100 s
RUNS = 2
# Compared over their first 20 s: the 50-vehicle frame level with background stations, whose
# medium both engines run as the same compiled code (network/radio/medium.py), and whose
# numpy loop around it took 2 of the suite's CPU-minutes; the golden numbers hold its 100 s.
SHORT = {"cacc-sinusoid-80211p-50-background": 20.0}


def platoon_scenarios() -> list[str]:
    return [name for name in library_names() if load(name).scenario.kind == "platoon"]


def compiled_scenarios(kernel: bool) -> list[str]:
    return [name for name in platoon_scenarios() if compiled.can_run(build_model(load(name))) == kernel]


@pytest.mark.parametrize("name", compiled_scenarios(kernel=False))
def test_a_builtin_scenario_without_a_kernel_runs_on_the_numpy_loop(name):
    loaded = load(name, ["simulation.duration=1.0"])
    result = simulate(build_model(loaded), run_keys(loaded.scenario.seed, 1))
    assert result.engine == "numpy"


@pytest.mark.parametrize("name", compiled_scenarios(kernel=True))
def test_engines_agree_on_the_builtin_scenario(name):
    loaded = load(name)
    sc = loaded.scenario
    overrides = [f"runs={min(sc.runs, RUNS)}"]
    horizon = SHORT.get(name, HORIZON)
    if sc.simulation.duration > horizon:
        overrides.append(f"simulation.duration={horizon}")
    loaded = load(name, overrides)
    model = build_model(loaded)
    fast, reference = both_engines(model, run_keys(loaded.scenario.seed, loaded.scenario.runs))
    assert np.ptp(reference.position[:, :, 0]) > 10.0  # the platoon moved: not a vacuous comparison
    assert_engines_agree(fast, reference)


def test_the_compared_scenarios_have_every_compiled_controller():
    controllers = {load(name).scenario.controller.type for name in compiled_scenarios(kernel=True)}
    assert {"adaptive-sync", "linear-consensus", "resilient-consensus", "acc", "cacc", "ploeg", "flatbed",
            "consensus"} <= controllers
    detectors = {load(name).scenario.controller.detector for name in compiled_scenarios(kernel=True)
                 if load(name).scenario.controller.type == "resilient-consensus"}
    assert detectors == {"seed", "predictive"}
