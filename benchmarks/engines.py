"""What the throughput benchmarks share: timing rules and the cases every script runs.

Each figure is the median of repeated wall-clock measurements (time.perf_counter), after
a warm-up run (imports, compiled kernels loaded from Numba's cache). "Simulation alone"
is platoonlab.core.engine.simulate on a built model (platoonlab) or the stepping loop
(SUMO); "end to end" adds what a user waits for: the model built, the run folder written
(manifest, Parquet time series, metrics; no HTML report) or SUMO's FCD output file.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import platoonlab
from platoonlab.core.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.run.pipeline import run_scenario
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load


def median_wall(fn, repeat: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def median_reported(fn, repeat: int, *fields: str) -> list[float]:
    """For a run that times itself (SUMO): the median of each reported field over
    ``repeat`` calls after a warm-up call."""
    fn()
    reports = [fn() for _ in range(repeat)]
    return [statistics.median(getattr(r, name) for r in reports) for name in fields]


def simulation(name: str, overrides: list[str], engine: str):
    """A zero-argument function that simulates the scenario on ``engine``, and its model."""
    loaded = load(name, overrides + [f"simulation.engine={engine}"])
    model = build_model(loaded)
    keys = run_keys(loaded.scenario.seed, loaded.scenario.runs)

    def run():
        result = simulate(model, keys)
        assert result.engine == engine
        return result
    return run, model


def end_to_end(name: str, overrides: list[str], engine: str):
    """Load, build, simulate and write the run folder (no report) into a scratch folder."""
    def run():
        with tempfile.TemporaryDirectory() as tmp:
            _, execution = run_scenario(load(name, overrides + [f"simulation.engine={engine}"]), Path(tmp) / "run",
                                        report=False)
            assert execution.manifest["engine"] == engine
    return run


def vehicle_steps(model) -> int:
    return model.vehicles.n * model.grid.n_steps


def environment() -> dict:
    return {"platoonlab": platoonlab.__version__, "python": platform.python_version(), "numpy": np.__version__,
            "numba": _version("numba"), "sumo": _version("libsumo"), "machine": platform.machine(),
            "cpus": len(os.sched_getaffinity(0)), "load_average_1min": round(os.getloadavg()[0], 2),
            "date": time.strftime("%Y-%m-%d")}


def _version(module: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(module)
    except Exception:
        return None


def print_table(rows: list[dict]) -> None:
    print(f"{'case':<62} {'wall [s]':>10} {'veh-steps/s':>12} {'vs ref':>8}")
    for r in rows:
        ratio = r.get("speedup_vs_reference")
        print(f"{r['case']:<62} {r['wall_s']:>10.4f} {r['vehicle_steps_per_s']:>12.3e} "
              f"{'' if ratio is None else f'{ratio:8.1f}'}")
