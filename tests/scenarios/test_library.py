"""Every built-in scenario validates, builds and runs (short horizon)."""

import numpy as np
import pytest

from platoonlab.platoon.run import execute
from platoonlab.scenario.load import library_names, load

# The platoon kind's built-ins (tests/junction, tests/dmpc and tests/manoeuvres hold the others').
NAMES = [n for n in library_names() if not n.startswith(("junction-", "dmpc-")) and load(n).scenario.kind == "platoon"]


def test_the_library_covers_the_seed_numerical_analysis():
    for topo in ("lpf", "pf", "blf", "br"):
        assert f"{topo}-trapezoid" in NAMES and f"{topo}-wltc" in NAMES
    for name in ("lpf-trapezoid-bernoulli", "lpf-trapezoid-gilbert-elliott", "lpf-disturbance"):
        assert name in NAMES


@pytest.mark.parametrize("name", NAMES)
def test_builtin_scenario_runs(name):
    loaded = load(name, ["simulation.duration=20", "runs=1"])
    assert loaded.scenario.description
    out = execute(loaded)
    res = out.result
    assert np.isfinite(res.position).all() and np.isfinite(res.speed).all()
    # (cacc-braking-lossy brakes at t = 20 s: its collisions come later, by design.)
    assert res.min_gap.min() > 0 and not res.collisions
    n = out.model.vehicles.n
    assert res.position.shape[2] == n


def test_every_builtins_resolved_scenario_loads_back_unchanged(tmp_path):
    """A run folder's scenario.toml (every default written out) runs again as it is: the
    default Nakagami bands of the 802.11p built-ins were refused ("a valid tuple")."""
    from platoonlab.scenario.load import dump

    for name in library_names():
        text = dump(load(name).scenario)
        path = tmp_path / f"{name}.toml"
        path.write_text(text, encoding="utf-8")
        assert dump(load(path).scenario) == text, name


def test_seed_platoon_sizes_and_disturbance_amplitudes():
    for name in NAMES:
        sc = load(name).scenario
        if sc.controller.type in ("adaptive-sync", "linear-consensus"):  # the seed's scenarios
            assert sc.platoon.followers == (5 if name == "lpf-disturbance" else 7)
    sc = load("lpf-disturbance").scenario
    (dist,) = sc.disturbances
    assert dist.amplitude == [2.0, 3.0, 1.0, 1.5, 2.5] and dist.t_start == 20.0 and dist.omega == 1.0


def test_disturbance_case_excites_the_followers_only_after_20_s():
    out = execute(load("lpf-disturbance", ["simulation.duration=40"]))
    res = out.result
    e = np.abs(res.spacing_error[:, 0])
    before = e[(res.time > 5) & (res.time < 10)].max()  # the leader cruises before t = 10 s
    after = e[res.time > 21].max()
    assert before < 1e-6 < after
