"""Run a DMPC scenario: the trajectories (one tidy table), its metrics and rounds."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from ..control.dmpc.simulate import DmpcRun, simulate_dmpc
from ..scenario.load import LoadedScenario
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
    """One row per (time, vehicle) of run 0; control is the applied DMPC input u (null for the leader)."""
    K1, n, _ = run.states.shape
    err = run.states - run.desired
    pad = lambda x: np.vstack([x, np.full((1,) + x.shape[1:], np.nan)])  # noqa: E731 - inputs have K rows
    inputs = pad(run.inputs)
    inputs[:-1, 0] = np.nan  # the leader has no DMPC input
    delta = np.vstack([np.full((1, n), np.nan), np.diff(run.states[..., 2], axis=0)])
    mode = np.full((K1, n), -1)  # -1: the leader, and the last sample (no input applied)
    mode[:-1, 1:] = run.mode
    return pa.table({
        "run": np.zeros(K1 * n, dtype=np.int32),
        "time": np.repeat(run.time, n), "vehicle": np.tile(np.arange(n, dtype=np.int32), K1),
        "position": run.states[..., 0].ravel(), "speed": run.states[..., 1].ravel(),
        "acceleration": run.states[..., 2].ravel(), "position_error": err[..., 0].ravel(),
        "speed_error": err[..., 1].ravel(), "acceleration_error": err[..., 2].ravel(),
        "control": inputs.ravel(), "delta_a": delta.ravel(), "mode": mode.ravel().astype(np.int32)})
