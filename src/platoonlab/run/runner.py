"""From a loaded scenario to a simulated result (no files written here)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from ..core.engine import Model, SimResult, simulate
from ..core.rng import RunKey, run_keys
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario


@dataclass
class RunOutput:
    loaded: LoadedScenario
    model: Model
    keys: list[RunKey]
    result: SimResult
    elapsed: float  # wall time of the simulation [s]


def execute(loaded: LoadedScenario, progress: Callable[[int], None] | None = None) -> RunOutput:
    model = build_model(loaded)
    keys = run_keys(loaded.scenario.seed, loaded.scenario.runs)
    start = time.perf_counter()
    result = simulate(model, keys, progress=progress)
    return RunOutput(loaded, model, keys, result, time.perf_counter() - start)
