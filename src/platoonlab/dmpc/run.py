"""Run a DMPC scenario and write its run folder (trajectories, metrics, plots, report)."""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..control.dmpc.simulate import DmpcRun, simulate_dmpc
from ..run.folders import atomic_folder
from ..run.results import scenario_identity
from ..scenario.load import LoadedScenario, dump
from .build import DmpcSetup, setup_of
from .metrics import dmpc_metrics


@dataclass
class DmpcOutput:
    loaded: LoadedScenario
    setup: DmpcSetup
    run: DmpcRun
    metrics: dict
    elapsed: float


def execute_dmpc(loaded: LoadedScenario, progress=None) -> DmpcOutput:
    sc = loaded.scenario
    try:
        setup = setup_of(sc)
    except Exception as exc:
        from ..core.errors import InputError

        if isinstance(exc, InputError):
            raise exc.located(source=loaded.source) from None
        raise
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy's "solution may be inaccurate" (counted in the outcomes)
        run = simulate_dmpc(**setup.kwargs(sc), progress=progress)
    elapsed = time.perf_counter() - start
    return DmpcOutput(loaded, setup, run, dmpc_metrics(run, sc, setup.eps), elapsed)


def table(run: DmpcRun) -> pa.Table:
    K1, n, _ = run.states.shape
    err = run.states - run.desired
    pad = lambda x: np.vstack([x, np.full((1,) + x.shape[1:], np.nan)])  # noqa: E731 - inputs have K rows
    inputs = pad(run.inputs)
    inputs[:-1, 0] = np.nan  # the leader has no DMPC input
    delta = np.vstack([np.full((1, n), np.nan), np.diff(run.states[..., 2], axis=0)])
    mode = np.full((K1, n), -1)  # -1: the leader, and the last sample (no input applied)
    mode[:-1, 1:] = run.mode
    return pa.table({
        "time": np.repeat(run.time, n), "vehicle": np.tile(np.arange(n, dtype=np.int32), K1),
        "position": run.states[..., 0].ravel(), "speed": run.states[..., 1].ravel(),
        "acceleration": run.states[..., 2].ravel(), "position_error": err[..., 0].ravel(),
        "speed_error": err[..., 1].ravel(), "acceleration_error": err[..., 2].ravel(),
        "input": inputs.ravel(), "delta_a": delta.ravel(), "mode": mode.ravel().astype(np.int32)})


def write_dmpc_folder(output: DmpcOutput, out_dir: Path, force: bool = False, report: bool = True) -> Path:
    sc = output.loaded.scenario
    with atomic_folder(out_dir, force) as tmp:
        resolved = dump(sc)
        (tmp / "scenario.toml").write_text(resolved)
        manifest = {**scenario_identity(output.loaded, resolved, output.elapsed), "kind": "dmpc", "T": sc.T,
                    "horizon": sc.horizon, "duration": sc.duration, "steps": output.setup.steps,
                    "solver": sc.solver, "plant": sc.plant.type, "delays": sc.delays.type}
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        metrics = dict(output.metrics)
        metrics["rounds_detail"] = [{"k": int(k), "n_k": int(n), "stale": len(s)} for k, n, s in output.run.rounds]
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        pq.write_table(table(output.run), tmp / "timeseries.parquet")
        if report:
            from .plots import write_dmpc_report

            write_dmpc_report(tmp, output)
    return Path(out_dir)
