"""What the throughput benchmarks share: timing rules and the cases every script runs.

Each figure is the median of repeated wall-clock measurements (time.perf_counter), after
a warm-up run (imports, compiled kernels loaded from Numba's cache). "Simulation alone"
is platoonlab.engine.simulate on a built model (platoonlab) or the stepping loop
(SUMO); "end to end" adds what a user waits for: the model built, the run folder written
(manifest, Parquet time series, metrics; no HTML report) or SUMO's FCD output file.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import platoonlab
from platoonlab.engine import simulate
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


@contextmanager
def one_core():
    """Run the per-core cases on one CPU (the first this process may use), the reference
    and the measured alike. This VM's second vCPU intermittently runs at ~60 % speed
    (benchmarks/README.md): unpinned, a ratio depended on where the scheduler happened to
    put each of its two sides."""
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    cpus = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cpus)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, cpus)


def alternated(reference, measured, repeat: int, per_reference: int = 5, warm: int = 4) -> tuple[float, float]:
    """Medians of ``reference()`` (seconds it reports) and of ``measured()``'s wall time,
    the calls alternated, so that both medians come from the same minutes of a machine
    whose speed changes from minute to minute: one reference call, then ``warm`` measured
    calls not timed and ``per_reference`` timed ones. The reference (SUMO, 30x longer)
    leaves caches and predictors to its own code: the calls after it took 3.2, 2.7, 2.4,
    2.3 ms, then 2.25 ms from the fifth on, the time of back-to-back calls."""
    reference()
    measured()
    ref, times = [], []
    for _ in range(repeat):
        ref.append(reference())
        for _ in range(warm):
            measured()
        for _ in range(per_reference):
            start = time.perf_counter()
            measured()
            times.append(time.perf_counter() - start)
    return statistics.median(ref), statistics.median(times)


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
            "cpu": _cpu(), "cpus": len(os.sched_getaffinity(0)), "load_average_1min": round(os.getloadavg()[0], 2),
            "date": time.strftime("%Y-%m-%d")}


def _cpu() -> str | None:
    """The processor's name and widest vector extension: the VM is not always on the same
    host, and Numba compiles for what it finds (AVX-512 or AVX2)."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return None
    name = next((line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("model name")), "?")
    flags = next((line.split(":", 1)[1].split() for line in info.splitlines() if line.startswith("flags")), [])
    return f"{name}, {'AVX-512' if 'avx512f' in flags else 'AVX2' if 'avx2' in flags else 'no AVX2'}"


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


class Rows:
    """The table of one script: each case's wall time and vehicle-steps per second, and its
    ratio to the reference rate (SUMO's simulation alone) when there is one."""

    def __init__(self):
        self.rows: list[dict] = []

    def add(self, case: str, wall: float, model, runs: int = 1, reference: float | None = None) -> float:
        rate = runs * vehicle_steps(model) / wall
        self.rows.append({"case": case, "wall_s": wall, "runs": runs, "vehicles": model.vehicles.n,
                          "vehicle_steps_per_s": rate,
                          "speedup_vs_reference": None if reference is None else rate / reference})
        return rate

    def reference(self, case: str, wall: float, model) -> float:
        rate = self.add(case, wall, model)
        self.rows[-1]["speedup_vs_reference"] = 1.0
        return rate


def engine_cases(rows: Rows, name: str, model, repeat: int, batch: int, big: int, reference: float | None,
                 compiled_single: float | None = None) -> None:
    """The cases every throughput script runs on the scenario ``name`` (its built ``model``):
    one run on each engine (simulation alone, end to end), a batch of runs and one large
    platoon, each recorded every 0.1 s but the single runs (every step). The single runs and
    the large platoon run on one core (:func:`one_core`), the batch on every core.
    ``compiled_single``: the compiled one run's time when measured alternated with the
    reference (:func:`alternated`)."""
    with one_core():
        if compiled_single is None:
            compiled, _ = simulation(name, [], "compiled")
            compiled_single = median_wall(compiled, repeat)
        numpy_run, _ = simulation(name, [], "numpy")
        rows.add("compiled, one run, every step recorded: simulation alone", compiled_single, model,
                 reference=reference)
        rows.add("numpy, one run, every step recorded: simulation alone", median_wall(numpy_run, repeat), model,
                 reference=reference)
        rows.add("compiled, one run: end to end (build, simulate, run folder)",
                 median_wall(end_to_end(name, [], "compiled"), repeat), model, reference=reference)
        rows.add("numpy, one run: end to end (build, simulate, run folder)",
                 median_wall(end_to_end(name, [], "numpy"), repeat), model, reference=reference)

    compiled_batch, batch_model = simulation(name, [f"runs={batch}", "simulation.record_period=0.1"], "compiled")
    rows.add(f"compiled, batch of {batch} runs recorded every 0.1 s (all cores)",
             median_wall(compiled_batch, repeat), batch_model, runs=batch, reference=reference)
    small = max(1, batch // 10)
    numpy_batch, _ = simulation(name, [f"runs={small}", "simulation.record_period=0.1"], "numpy")
    rows.add(f"numpy, batch of {small} runs recorded every 0.1 s", median_wall(numpy_batch, 1), batch_model,
             runs=small, reference=reference)

    big_over = [f"platoon.followers={big - 1}", "simulation.record_period=0.1"]
    with one_core():
        compiled_big, big_model = simulation(name, big_over, "compiled")
        rows.add(f"compiled, one run of {big} vehicles recorded every 0.1 s",
                 median_wall(compiled_big, repeat), big_model, reference=reference)
        numpy_big, _ = simulation(name, big_over, "numpy")
        rows.add(f"numpy, one run of {big} vehicles recorded every 0.1 s", median_wall(numpy_big, 1), big_model,
                 reference=reference)
