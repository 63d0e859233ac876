"""Full-length built-in scenarios (slow): the seed's tracking claims over whole profiles."""

import numpy as np
import pytest

from platoonlab.platoon.run import execute
from platoonlab.scenario.load import load

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("topology", ["lpf", "pf", "blf", "br"])
@pytest.mark.parametrize("profile", ["trapezoid", "wltc"])
def test_full_profile_is_tracked_without_collision_and_gains_stay_bounded(topology, profile):
    out = execute(load(f"{topology}-{profile}"))
    res = out.result
    assert not res.collisions and res.min_gap.min() > 2.0
    # 5 m desired gaps; the worst transient stays under 3 m, except P-F on the WLTC cycle
    # (5.74 m): when it drives off after the stop at ~600 s. Its followers came to rest
    # 0.78 m closer than their gaps (they stop, they no longer reverse to correct it: the
    # reversing model gave 2.70 m), and with predecessor information only each starts
    # ~0.5 s after the one ahead; the last one trails by 5.7 m before it catches up.
    bound = 6.0 if (topology, profile) == ("pf", "wltc") else 3.0
    assert np.abs(res.spacing_error).max() < bound
    # Adaptive gains grow (the squares of the errors feed them) and stay bounded: the
    # worst, broadcast with 7 links per vehicle, reaches ~17x its initial rho.
    g = res.gains[:, 0]
    initial = g[0]
    assert np.all(np.isfinite(g)) and np.all(g[-1] >= initial) and np.all(g[-1] < 25 * initial)
    if profile == "trapezoid":
        # The leader cruises from t = 70 s: the errors vanish and the gains settle.
        late = g[-1] - g[np.searchsorted(res.time, 80.0)]
        assert np.all(late <= 1e-3 * (g[-1] - initial) + 1e-9)


@pytest.mark.parametrize("name", ["lpf-trapezoid-bernoulli", "lpf-trapezoid-gilbert-elliott"])
def test_monte_carlo_losses_never_collide_and_always_converge(name):
    out = execute(load(name, ["runs=40", "simulation.record_period=0.1"]))
    res = out.result
    assert res.position.shape[1] == 40
    assert not res.collisions and res.min_gap.min() > 1.0
    # The leader cruises again from t = 70 s: every run is back in formation at 100 s.
    assert np.abs(res.spacing_error[-1]).max() < 1e-2
    # Losses matter: bursty losses give larger worst transients than i.i.d. ones.
    worst = np.abs(res.spacing_error).max(axis=(0, 2))
    assert worst.min() > 0.5
