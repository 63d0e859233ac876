"""Synthetic platoon run folders for the plot tests, laid out as the run folder writer lays
them out (platoon/kind.py: rows ordered (run, time, vehicle) and (run, time, link), the
leader's spacing error null), with the arrays they hold returned for expected values.

Row groups are deliberately small and not a multiple of one run's rows, so no reader can
rely on row groups aligning with runs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

DT = 0.01
ROW_GROUP = 5_003  # rows: not a multiple of any run's rows below


@dataclass
class Folder:
    path: Path
    time: np.ndarray  # (R,)
    vehicle: dict[str, np.ndarray]  # column -> (B, R, N), NaN where no value
    receivers: np.ndarray  # (E,)
    senders: np.ndarray
    link: dict[str, np.ndarray]  # column -> (B, R, E)


def lpf_links(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Leader-predecessor-follower links i <- 0 and i <- i-1, by (receiver, sender)."""
    pairs = sorted({(i, 0) for i in range(1, n)} | {(i, i - 1) for i in range(1, n)})
    return np.array([r for r, _ in pairs]), np.array([s for _, s in pairs])


def _rows(x: np.ndarray) -> np.ndarray:
    """(B, R, M) -> rows ordered (run, time, m)."""
    return np.ascontiguousarray(x).ravel()


def vehicle_arrays(runs: int, steps: int, n: int, seed: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Smooth per-run series with a visible spread over runs."""
    rng = np.random.default_rng(seed)
    time = np.arange(steps) * DT
    walk = np.cumsum(rng.normal(0.0, 0.02, (runs, steps, n)), axis=1)
    speed = 20.0 + np.sin(time / 3.0)[None, :, None] + walk
    position = np.cumsum(speed, axis=1) * DT - 10.0 * np.arange(n)
    acceleration = np.gradient(speed, DT, axis=1)
    control = acceleration + rng.normal(0.0, 0.01, acceleration.shape)
    spacing_error = 0.5 * np.sin(time / 2.0)[None, :, None] * rng.uniform(0.5, 1.5, (runs, 1, n)) + walk
    spacing_error[:, :, 0] = np.nan  # the leader has no predecessor
    return time, {"position": position, "speed": speed, "acceleration": acceleration, "control": control,
                  "spacing_error": spacing_error}


def link_arrays(runs: int, steps: int, n_links: int, seed: int, on_lattice: bool = True) -> dict[str, np.ndarray]:
    """Information ages (whole multiples of DT like beacons, or arbitrary floats) and gains."""
    rng = np.random.default_rng(seed + 1)
    if on_lattice:
        age = rng.integers(0, 16, (runs, steps, n_links)) * DT
    else:
        age = rng.uniform(0.1, 0.2, (runs, steps, n_links))
    growth = np.linspace(1.0, 2.0, steps)[None, :, None] * rng.uniform(0.9, 1.1, (runs, 1, n_links))
    return {"age": age, "rho": growth, "beta": 4.0 * growth, "gamma": 2.0 * growth}


def write_timeseries(path: Path, time: np.ndarray, columns: dict[str, np.ndarray], drop=None) -> None:
    """``columns`` (B, R, N) as timeseries.parquet; ``drop``: a boolean (B, R, N) of rows to leave out."""
    runs, steps, n = next(iter(columns.values())).shape
    table = {"run": np.repeat(np.arange(runs, dtype=np.int32), steps * n),
             "time": np.tile(np.repeat(time, n), runs),
             "vehicle": np.tile(np.arange(n, dtype=np.int32), steps * runs)}
    table.update({name: _rows(values) for name, values in columns.items()})
    arrays = {name: pa.array(v, mask=np.isnan(v)) if name == "spacing_error" else pa.array(v)
              for name, v in table.items()}
    out = pa.table(arrays)
    if drop is not None:
        out = out.filter(pa.array(~_rows(drop)))
    pq.write_table(out, path, row_group_size=ROW_GROUP)


def write_links(path: Path, time: np.ndarray, receivers, senders, columns: dict[str, np.ndarray]) -> None:
    runs, steps, e = next(iter(columns.values())).shape
    table = {"run": np.repeat(np.arange(runs, dtype=np.int32), steps * e),
             "time": np.tile(np.repeat(time, e), runs),
             "receiver": np.tile(receivers.astype(np.int32), steps * runs),
             "sender": np.tile(senders.astype(np.int32), steps * runs)}
    table.update({name: _rows(values) for name, values in columns.items()})
    pq.write_table(pa.table(table), path, row_group_size=ROW_GROUP)


def write_folder(path: Path, runs: int, steps: int, n: int, seed: int = 0, on_lattice: bool = True) -> Folder:
    """A complete platoon run folder of ``runs`` x ``steps`` instants x ``n`` vehicles."""
    path.mkdir(parents=True, exist_ok=True)
    time, vehicle = vehicle_arrays(runs, steps, n, seed)
    receivers, senders = lpf_links(n)
    link = link_arrays(runs, steps, receivers.size, seed, on_lattice)
    write_timeseries(path / "timeseries.parquet", time, vehicle)
    write_links(path / "links.parquet", time, receivers, senders, link)
    manifest = {"kind": "platoon", "scenario_name": "synthetic", "runs": runs, "dt": DT,
                "duration": steps * DT, "record_period": DT, "attack_windows": []}
    (path / "manifest.json").write_text(json.dumps(manifest))
    (path / "metrics.json").write_text(json.dumps({"settling_band": 0.1, "runs": runs}))
    return Folder(path, time, vehicle, receivers, senders, link)
