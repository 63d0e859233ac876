"""The compiled tick and the numpy loop agree on every built-in platoon scenario."""

import numpy as np
import pytest

from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import library_names, load
from tests.engine.agreement import assert_engines_agree, both_engines

HORIZON = 100.0  # [s]: the WLTC scenarios (1800 s) are compared over their first 100 s
RUNS = 2


def platoon_scenarios() -> list[str]:
    return [name for name in library_names() if load(name).scenario.kind == "platoon"]


@pytest.mark.parametrize("name", platoon_scenarios())
def test_engines_agree_on_the_builtin_scenario(name):
    loaded = load(name)
    sc = loaded.scenario
    overrides = [f"runs={min(sc.runs, RUNS)}"]
    if sc.simulation.duration > HORIZON:
        overrides.append(f"simulation.duration={HORIZON}")
    loaded = load(name, overrides)
    model = build_model(loaded)
    fast, reference = both_engines(model, run_keys(loaded.scenario.seed, loaded.scenario.runs))
    assert np.ptp(reference.position[:, :, 0]) > 10.0  # the platoon moved: not a vacuous comparison
    assert_engines_agree(fast, reference)


def test_the_scenario_list_has_every_platoon_controller():
    controllers = {load(name).scenario.controller.type for name in platoon_scenarios()}
    assert {"adaptive-sync", "linear-consensus", "resilient-consensus", "acc", "cacc", "ploeg", "flatbed",
            "consensus"} <= controllers
