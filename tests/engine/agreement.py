"""How the two engines are compared: every recorded quantity of the compiled tick against
the numpy reference loop, for the same model and run keys."""

from __future__ import annotations

import numpy as np

from platoonlab.engine import compiled
from platoonlab.engine import simulate_numpy

TOLERANCE = 1e-12  # [m], [m/s], [m/s^2], [s] and the controllers' per-link quantities


def both_engines(model, keys):
    fast = compiled.simulate(model, keys)
    assert fast.engine == "compiled"
    return fast, simulate_numpy(model, keys)


def largest_differences(fast, reference) -> dict[str, float]:
    """Largest |compiled - numpy| per quantity; a nan must sit where the other has one."""
    pairs = {name: (getattr(fast, name), getattr(reference, name))
             for name in ("position", "speed", "acceleration", "control", "age", "min_gap")}
    pairs.update({f"link:{name}": (fast.link_records[name], reference.link_records[name])
                  for name in reference.link_records})
    out = {}
    for name, (a, b) in pairs.items():
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
        finite = np.isfinite(a) & np.isfinite(b)
        np.testing.assert_array_equal(a[~finite], b[~finite], err_msg=name)  # same infinities
        out[name] = float(np.abs(a[finite] - b[finite]).max(initial=0.0))
    return out


def assert_engines_agree(fast, reference) -> None:
    differences = largest_differences(fast, reference)
    worst = {name: d for name, d in differences.items() if d > TOLERANCE}
    assert not worst, f"compiled and numpy engines differ: {worst}"
    events = lambda r: [(e.run, e.vehicle, e.time, e.gap) for e in r.collisions]  # noqa: E731
    assert events(fast) == events(reference)
