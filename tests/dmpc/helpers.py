"""Shared helpers of the DMPC tests: runs of built-in scenarios, errors, optimization instants."""

from __future__ import annotations

import numpy as np

from platoonlab.platoon.run import execute
from platoonlab.scenario.load import load

NO_DELAY = 'network.delay={ type = "constant", value = 0.0 }'


def run(name: str, *sets: str):
    """(output, result, records (dict name -> (R, B, N)))."""
    output = execute(load(name, list(sets)))
    return output, output.result, output.result.vehicle_records


def errors(result, run_index: int = 0) -> np.ndarray:
    """(R, n-1, 3) followers' position, speed, acceleration errors to the leader (desired
    distance d_i from the scenario's lengths and spacing)."""
    model = result.model
    d = np.concatenate([[0.0], np.cumsum(model.vehicles.length[:-1] + model.desired_gap(np.zeros(1))[0])])
    x = result.states[:, run_index, :, :3]
    err = x[:, 1:] - x[:, :1]
    err[..., 0] += d[1:]
    return err


def instants(records, run_index: int = 0) -> np.ndarray:
    """Indices of the recorded steps at which a round started (the cumulative count rose)."""
    rounds = records["dmpc_rounds"][:, run_index, 1]
    return np.flatnonzero(np.diff(np.r_[0.0, rounds]) > 0)
