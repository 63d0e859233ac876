"""From a loaded scenario to a simulated result (no run folder written here)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..core.errors import InputError
from ..core.model import Model, SimResult
from ..core.rng import RunKey, run_keys
from ..engine import simulate
from ..run.folders import ScratchDir
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario
from ..scenario.schema import SumoBackendSpec


@dataclass
class RunOutput:
    loaded: LoadedScenario
    model: Model
    keys: list[RunKey]
    result: SimResult
    elapsed: float  # wall time of the simulation [s]
    extra_dirs: dict[str, Path] = field(default_factory=dict)  # folders to copy into the run folder
    _keep: list = field(default_factory=list, repr=False)  # owners of temporary folders


def execute(loaded: LoadedScenario, progress: Callable[[int], None] | None = None) -> RunOutput:
    """Every run of ``loaded`` in one batch."""
    model = build_model(loaded)
    return execute_runs(loaded, model, run_keys(loaded.scenario.seed, loaded.scenario.runs), progress)


def execute_runs(loaded: LoadedScenario, model: Model, keys: list[RunKey],
                 progress: Callable[[int], None] | None = None) -> RunOutput:
    """The runs ``keys`` of ``loaded`` (a chunk of its runs: batch == singles, bit for bit)."""
    backend = loaded.scenario.backend
    start = time.perf_counter()
    if isinstance(backend, SumoBackendSpec):
        return _cosimulate(loaded, model, keys, backend, progress, start)
    result = simulate(model, keys, progress=progress)
    return RunOutput(loaded, model, keys, result, time.perf_counter() - start)


def _cosimulate(loaded, model, keys, spec: SumoBackendSpec, progress, start) -> RunOutput:
    """One SUMO instance per run, one after the other; results stacked along the run axis."""
    if model.integrator not in ("plexe-euler", "plexe-ballistic"):
        raise InputError("SUMO moves the vehicles with its own update: use plexe-euler or plexe-ballistic",
                         field="simulation.integrator")
    if spec.net is not None and not spec.route:
        raise InputError("a user's network needs the route's edge ids", field="backend.route")
    from ..adapters.sumo.cosim import SumoBackend, SumoPlant

    net = None if spec.net is None else (loaded.base_dir / spec.net)
    if net is not None and not net.is_file():
        raise InputError(f"no such network file: {net}", field="backend.net")
    backend = SumoBackend(net, tuple(spec.route), spec.depart_offset)
    tmp = ScratchDir("cosim")
    folder = tmp.path
    results = []
    for key in keys:
        plant = SumoPlant(model, backend, folder / f"run{key.index}", ballistic=model.integrator == "plexe-ballistic")
        try:
            results.append(simulate(model, [key], progress=progress, plant=plant))
        finally:
            plant.close()
    result = _stack(results)
    return RunOutput(loaded, model, keys, result, time.perf_counter() - start, {"sumo": folder}, [tmp])


def _stack(results: list[SimResult]) -> SimResult:
    first = results[0]
    collisions = []
    for b, res in enumerate(results):
        for event in res.collisions:
            event.run = b
            collisions.append(event)
    cat = lambda name: np.concatenate([getattr(r, name) for r in results], axis=1)  # noqa: E731
    return SimResult(time=first.time, states=cat("states"), age=cat("age"),
                     link_records={name: np.concatenate([r.link_records[name] for r in results], axis=1)
                                   for name in first.link_records},
                     min_gap=np.concatenate([r.min_gap for r in results]), collisions=collisions, model=first.model,
                     vehicle_records={name: np.concatenate([r.vehicle_records[name] for r in results], axis=1)
                                      for name in first.vehicle_records})
