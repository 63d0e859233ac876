"""Shared helpers: scenarios built in code from a small base, run through the library."""

from __future__ import annotations

import copy
from pathlib import Path

from platoonlab.engine import simulate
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


def exact_delay_margin(k: float, gains=(1.0, 2.0, 0.5), lag: float = 0.5) -> float:
    """Smallest tau with a root of s^2 (T s + 1) + k p(s) e^{-s tau} on the imaginary axis,
    p = rho + beta s + gamma s^2: the exact margin of one follower listening to k links
    (the reference the analysis tests compare with, computed independently of them)."""
    import numpy as np
    from scipy.optimize import brentq

    rho, beta, gamma = gains
    p = lambda s: rho + beta * s + gamma * s * s  # noqa: E731
    plant = lambda s: s * s * (lag * s + 1)  # noqa: E731
    f = lambda w: abs(k * p(1j * w)) - abs(plant(1j * w))  # noqa: E731
    ws = np.logspace(-2, 2, 4000)
    values = [f(w) for w in ws]
    taus = []
    for a, b, fa, fb in zip(ws[:-1], ws[1:], values[:-1], values[1:]):
        if fa * fb < 0:
            w = brentq(f, a, b)
            phase = np.angle(-plant(1j * w) / (k * p(1j * w)))
            taus.append(((-phase) % (2 * np.pi)) / w)
    return min(taus)


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on (now)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
