"""Shared helpers: scenarios built in code from a small base, run through the library."""

from __future__ import annotations

import copy
from pathlib import Path

from platoonlab.core.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import LoadedScenario, validate

BASE = {
    "schema_version": 1,
    "name": "test",
    "seed": 3,
    "simulation": {"dt": 0.01, "duration": 10.0},
    "platoon": {"followers": 3, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
    "leader": {"type": "constant", "speed": 20.0},
    "spacing": {"type": "constant-distance", "distance": 5.0},
    "topology": {"type": "lpf"},
    "network": {"type": "beacon", "period": 0.1, "phase": "staggered",
                "latency": {"type": "uniform", "low": 0.01, "high": 0.05}, "loss": {"type": "none"}},
    "controller": {"type": "adaptive-sync", "gains": [1.0, 2.0, 0.5], "zeta": [0.01, 0.01, 0.01]},
}


def scenario(**changes) -> dict:
    """BASE with dotted-key changes, e.g. scenario(**{"network.loss": {...}})."""
    data = copy.deepcopy(BASE)
    for key, value in changes.items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return data


def model_of(data: dict, base_dir: Path | None = None):
    loaded = LoadedScenario(validate(data, "test.toml"), "test.toml", base_dir or Path("."))
    return build_model(loaded)


def run(data: dict, base_dir: Path | None = None, controller=None):
    model = model_of(data, base_dir)
    if controller is not None:
        from dataclasses import replace

        model = replace(model, controller=controller)
    return simulate(model, run_keys(data.get("seed", 0), data.get("runs", 1)))
