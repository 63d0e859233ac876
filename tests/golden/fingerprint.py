"""What a golden records of a built-in scenario: its metrics and samples of its trajectories.

Every number a run's metrics.json holds, and for a platoon the states (position, speed,
acceleration, control) of every vehicle of every run at eleven instants spread over the
run, plus each link's information age there: enough that a change in any part of the
tick (network, controller, plant, attack, detector) moves some number.
"""

from __future__ import annotations

import math

import numpy as np

GOLDEN_FILE = "builtins.json"
MAX_RUNS = 2  # the goldens' runs of each built-in (its own count when smaller)
SAMPLES = 11
WALL_CLOCK = ("solve_time",)  # metrics measured in seconds of computer time


def overrides_for(name: str) -> list[str]:
    from platoonlab.scenario.load import load

    runs = load(name).scenario.runs
    return [f"runs={min(runs, MAX_RUNS)}"]


def _numbers(value):
    """metrics.json as nested dicts and lists of floats (NaN and inf as strings)."""
    if isinstance(value, dict):  # wall-clock figures (the DMPC's solve times) are no golden
        return {str(k): _numbers(v) for k, v in value.items() if not str(k).startswith(WALL_CLOCK)}
    if isinstance(value, (list, tuple)):
        return [_numbers(v) for v in value]
    if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, str):
        return value if not isinstance(value, np.bool_) else bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else repr(x)
    if isinstance(value, np.ndarray):
        return _numbers(value.tolist())
    return repr(value)


def fingerprint(name: str) -> dict:
    from platoonlab.run.pipeline import execute
    from platoonlab.scenario.load import load

    execution = execute(load(name, overrides_for(name)))
    out = {"metrics": _numbers(execution.metrics)}
    result = execution.result
    result = getattr(result, "result", result)  # a platoon's RunOutput holds its SimResult
    states = getattr(result, "states", None)
    if states is not None and hasattr(result, "age"):
        rows = np.unique(np.linspace(0, states.shape[0] - 1, SAMPLES).round().astype(int))
        out["samples"] = {"time": _numbers(result.time[rows]),
                          "states": _numbers(states[rows]),
                          "age": _numbers(result.age[rows]),
                          "min_gap": _numbers(result.min_gap)}
    return out


def compare(expected, actual, where: str = "", atol: float = 1e-12, rtol: float = 1e-12) -> list[str]:
    """The paths at which ``actual`` departs from ``expected`` (numbers within atol + rtol |x|)."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict) or set(expected) != set(actual):
            return [f"{where}: keys {sorted(expected)} != {sorted(actual) if isinstance(actual, dict) else actual!r}"]
        return [d for k in expected for d in compare(expected[k], actual[k], f"{where}.{k}", atol, rtol)]
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(expected) != len(actual):
            return [f"{where}: length {len(expected)} != {len(actual) if isinstance(actual, list) else actual!r}"]
        return [d for i, (e, a) in enumerate(zip(expected, actual)) for d in compare(e, a, f"{where}[{i}]", atol, rtol)]
    if isinstance(expected, float) and isinstance(actual, (int, float)) and not isinstance(actual, bool):
        if abs(expected - actual) <= atol + rtol * abs(expected):
            return []
        return [f"{where}: {expected!r} != {actual!r} (diff {actual - expected:.3e})"]
    if expected != actual:
        return [f"{where}: {expected!r} != {actual!r}"]
    return []


# numpy's AVX-512 kernels (its X86_V4 dispatch targets) round some transcendental functions
# otherwise than its AVX2 ones (tests/junction/test_detection.py): goldens are recorded and
# checked with those targets off, so every x86-64 host computes the same last bits.
NUMPY_TARGETS_OFF = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}
