"""Empirical delay margin by simulation (issue 5, item 6).

The scenario runs in the prescribed-delay mode (every link delayed by the same tau: a
constant, or a sinusoid tau(t) = tau*/2 (1 + sin t) bounded by tau*), with the leader at
constant speed, the followers displaced +-0.1 m from formation and the saturation lifted
to +-1e6 m/s^2 (the margin of the linear loop: saturation turns an instability into a
bounded limit cycle that could pass for stable).

Criterion: the platoon *converges* when the largest |spacing error| over the last 10 % of
the horizon is below 0.9 x the largest over 40-50 % of it (the envelope still decays in the
second half: a growing or sustained oscillation fails) and below the initial one, or has
decayed to rounding noise. Near the margin the decay is slow, so a short horizon
under-estimates the margin: the horizon is a parameter (300 s resolves the L-P-F example
of the tests to within 0.02 s of the exact margin). The margin is the largest converging
tau*, found by bisection (stability is assumed to be lost once, at the margin).
"""

from __future__ import annotations

import copy

import numpy as np

from ..core.engine import simulate
from ..core.rng import run_keys
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario, validate


def _variant(loaded: LoadedScenario, tau: float, kind: str, duration: float) -> LoadedScenario:
    data = copy.deepcopy(loaded.scenario.model_dump(mode="json", exclude_none=True))
    if kind == "constant":
        delay = {"type": "constant", "value": tau}
    else:
        delay = {"type": "sinusoid", "mean": tau / 2, "amplitude": tau / 2, "omega": 1.0}
    data["network"] = {"type": "prescribed", "delay": delay}
    speed = data["leader"].get("v_initial", data["leader"].get("speed", 20.0))
    data["leader"] = {"type": "constant", "speed": speed}
    n = data["platoon"]["followers"]
    data["platoon"]["initial"] = {"position_error": [0.1 if i % 2 == 0 else -0.1 for i in range(n)]}
    data["platoon"]["u_min"], data["platoon"]["u_max"] = -1e6, 1e6
    data["simulation"].update({"duration": duration, "record_period": 0.1})
    data.update({"runs": 1, "attacks": [], "disturbances": []})
    return LoadedScenario(validate(data, loaded.source), loaded.source, loaded.base_dir)


def converges(loaded: LoadedScenario, tau: float, kind: str = "constant", duration: float = 300.0) -> bool:
    model = build_model(_variant(loaded, tau, kind, duration))
    e = np.abs(simulate(model, run_keys(0, 1)).spacing_error[:, 0])
    if not np.all(np.isfinite(e)):
        return False
    window = max(1, e.shape[0] // 10)
    start, middle, end = e[:window].max(), e[4 * window:5 * window].max(), e[-window:].max()
    if end < 1e-9 * start:  # decayed to rounding noise
        return True
    return bool(end < 0.9 * middle and end < start)


def empirical_delay_margin(loaded: LoadedScenario, kind: str = "constant", high: float = 2.0,
                           resolution: float = 0.01, duration: float = 300.0) -> float:
    """Largest delay bound [s] under which the platoon converges (to ``resolution``)."""
    if not converges(loaded, 0.0, kind, duration):
        return 0.0
    if converges(loaded, high, kind, duration):
        return high
    low = 0.0
    while high - low > resolution:
        mid = 0.5 * (low + high)
        if converges(loaded, mid, kind, duration):
            low = mid
        else:
            high = mid
    return low
