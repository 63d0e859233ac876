"""The bird's-eye animation draws a platoon that went unstable (its vehicles spread over
1e15 m, then overflow to inf) within the memory of a stable one: nothing it allocates is
sized by the values plotted (issue 27: lane marks every 12 m over the platoon's extent
once took 27.9 GiB)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from platoonlab.report import birdseye
from platoonlab.report.reduce import VehicleSeries

T, N = 401, 8


def series(spread: np.ndarray) -> VehicleSeries:
    """Vehicles 10 m apart times ``spread`` (T,), each moving at 20 m/s."""
    times = np.arange(T) * 0.1
    position = 20.0 * times[None, :] - 10.0 * np.arange(N)[:, None] * spread[None, :]
    error = (spread[None, :] - 1.0) * np.ones((N, 1))
    error[0] = np.nan
    return VehicleSeries(times=times, vehicles=np.arange(N), n_runs=1,
                         first_run={"position": position, "spacing_error": error, "speed": np.full((N, T), 20.0)})


def traced_peak(folder, vehicles) -> int:
    (folder / "plots").mkdir(parents=True, exist_ok=True)
    tracemalloc.start()
    try:
        (path,) = birdseye.write_animation(folder, vehicles, None, "t", max_frames=20)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert path.stat().st_size > 1000
    return peak


@pytest.mark.parametrize("blowup", ["1e15 m", "overflow to inf and nan"])
def test_an_unstable_platoon_is_drawn_within_the_memory_of_a_stable_one(blowup, tmp_path, monkeypatch):
    monkeypatch.setattr(birdseye.shutil, "which", lambda name: None)  # the GIF path: no ffmpeg needed
    stable = series(np.ones(T))
    spread = np.logspace(0, 15, T)
    if blowup != "1e15 m":
        spread[-50:] = np.inf
        spread[-10:] = np.nan
    with np.errstate(invalid="ignore"):
        unstable = series(spread)
    base = traced_peak(tmp_path / "stable", stable)
    grown = traced_peak(tmp_path / "unstable", unstable)
    assert grown < 1.5 * base + 2**20, (grown, base)
