"""Empirical delay margin by simulation (issue 5, item 6).

The scenario runs in the prescribed-delay mode (every link delayed by the same tau: a
constant, a sinusoid tau(t) = tau*/2 (1 + sin t) bounded by tau*, or a sawtooth rising at
1 s/s from 0 to tau*, the age of data sampled and held every tau*), with the leader at
constant speed, the followers displaced +-0.1 m from formation, the saturation lifted
to +-1e12 m/s^2 and the zero-order hold's standstill off (integrator "zoh-linear"): the
margin of the linear loop (saturation, and vehicles that stop instead of reversing, turn
an instability into a bounded limit cycle that could pass for stable).

Criterion: the platoon diverges when its largest |spacing error| grows beyond 1e8 times
the initial displacement (far past any physical meaning); it *converges* when the envelope
of |spacing error| (its maximum over each tenth of the second half of the horizon) decays,
the least-squares slope of its logarithm being negative, or has decayed to rounding
noise. A platoon is strongly non-normal: near the margin a 0.1 m displacement grows by
10^4 before it decays, so no bound on the transient is part of the criterion. Near the margin the decay rate tends to zero, so the horizon is a parameter (the
slope resolves the L-P-F example of the tests to within 0.01 s of the exact margin at
150 s). The margin is the largest converging tau*, found by bisection (stability is
assumed to be lost once, at the margin).
"""

from __future__ import annotations

import copy

import numpy as np

from ..core.rng import run_keys
from ..engine import simulate
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario, validate


GROWTH_LIMIT = 1e8  # growth beyond this factor: unstable (limits are lifted to 1e12 m/s^2)
NOISE = 1e-8  # [m] a spacing error this small at the end has decayed (rounding leaves ~1e-10 m at 300 s)


def fixed_gain_controller(links, gains: np.ndarray) -> dict:
    """A linear-consensus controller spec with the given (E, 3) per-link gains."""
    gains = np.asarray(gains, dtype=float)
    return {"type": "linear-consensus", "gains": gains[0].tolist(),
            "links": [{"receiver": int(r), "sender": int(s), "gains": g.tolist()}
                      for r, s, g in zip(links.receiver, links.sender, gains)]}


def prescribed_variant(loaded: LoadedScenario, delay: dict, keep_leader: bool = False,
                       duration: float | None = None, controller: dict | None = None,
                       displacement: float = 0.1) -> LoadedScenario:
    """The scenario with every link delayed by a prescribed law, one run, no attack or disturbance.

    keep_leader = False (the margin's test): leader at constant speed, followers displaced
    +-0.1 m, saturation lifted. keep_leader = True (string stability): the scenario's
    leader and limits, the platoon starting in formation. ``controller`` replaces the
    scenario's (e.g. fixed gains for an adaptive-sync scenario: the certificates are for
    fixed gains, and adaptation with lifted saturation is another system).
    """
    data = copy.deepcopy(loaded.scenario.model_dump(mode="json", exclude_none=True))
    data["network"] = {"type": "prescribed", "delay": delay}
    if not keep_leader:
        speed = data["leader"].get("v_initial", data["leader"].get("speed", 20.0))
        data["leader"] = {"type": "constant", "speed": speed}
        n = data["platoon"]["followers"]
        data["platoon"]["initial"] = {"position_error": [displacement * (1 if i % 2 == 0 else -1) for i in range(n)]}
        data["platoon"]["u_min"], data["platoon"]["u_max"] = -1e12, 1e12
        if data["simulation"].get("integrator", "zoh") == "zoh":
            data["simulation"]["integrator"] = "zoh-linear"  # no standstill either: the linear loop
    if duration is not None:
        data["simulation"]["duration"] = duration
    data["simulation"]["record_period"] = 0.1
    data.update({"runs": 1, "attacks": [], "disturbances": []})
    if controller is not None:
        data["controller"] = controller
    return LoadedScenario(validate(data, loaded.source), loaded.source, loaded.base_dir)


def _variant(loaded: LoadedScenario, tau: float, kind: str, duration: float, controller=None,
             displacement: float = 0.1) -> LoadedScenario:
    if kind == "constant":
        delay = {"type": "constant", "value": tau}
    elif kind == "sawtooth":
        if tau <= 0:
            delay = {"type": "constant", "value": 0.0}
        else:
            delay = {"type": "sawtooth", "low": 0.0, "high": tau}
    elif kind == "sinusoid":
        delay = {"type": "sinusoid", "mean": tau / 2, "amplitude": tau / 2, "omega": 1.0}
    else:
        raise ValueError(f"unknown delay family {kind!r}")
    return prescribed_variant(loaded, delay, duration=duration, controller=controller, displacement=displacement)


def converges(loaded: LoadedScenario, tau: float, kind: str = "constant", duration: float = 300.0,
              controller: dict | None = None, displacement: float = 0.1, growth_limit: float = GROWTH_LIMIT) -> bool:
    """displacement [m] of the followers at t = 0; growth_limit: growth factor taken as divergence.
    A long cascade (P-F, 11 followers) amplifies a displacement ~1e12-fold near the margin before
    it decays: checked near the exact margin with displacement 1e-9 m and growth_limit 1e15."""
    model = build_model(_variant(loaded, tau, kind, duration, controller, displacement))
    e = np.abs(simulate(model, run_keys(0, 1)).spacing_error[:, 0])
    if not np.all(np.isfinite(e)):
        return False
    start = e[0].max()
    if e.max() > growth_limit * start:  # left the small-signal regime: growth into the (lifted) limits
        return False
    half = e[e.shape[0] // 2:].max(axis=1)
    windows = np.array([w.max() for w in np.array_split(half, 10)])
    if windows[-1] < max(1e-9 * start, NOISE):  # decayed to rounding noise
        return True
    if not np.all(windows > 0):
        return True
    slope = np.polyfit(np.arange(windows.size), np.log(windows), 1)[0]
    return bool(slope < 0)


def empirical_delay_margin(loaded: LoadedScenario, kind: str = "constant", high: float = 2.0,
                           resolution: float = 0.01, duration: float = 300.0, controller: dict | None = None) -> float:
    """Largest delay bound [s] under which the platoon converges (to ``resolution``)."""
    if not converges(loaded, 0.0, kind, duration, controller):
        return 0.0
    if converges(loaded, high, kind, duration, controller):
        return high
    low = 0.0
    while high - low > resolution:
        mid = 0.5 * (low + high)
        if converges(loaded, mid, kind, duration, controller):
            low = mid
        else:
            high = mid
    return low
