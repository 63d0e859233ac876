"""The run folder: resolved scenario, manifest, tidy time series, metrics (plots are added
by :mod:`platoonlab.report`), written with :func:`platoonlab.run.folders.atomic_folder`.
"""

from __future__ import annotations

import hashlib
import json
import platform
import shutil
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from ..analysis.metrics import compute_metrics
from ..core.engine import BeaconConfig
from ..scenario.load import dump
from .folders import atomic_folder
from .runner import RunOutput


def timeseries_table(output: RunOutput) -> pa.Table:
    """Tidy long table, one row per (run, time, vehicle), sorted in that order."""
    res = output.result
    R, B, N = res.position.shape
    order = lambda x: np.ascontiguousarray(np.transpose(x, (1, 0, 2))).ravel()  # noqa: E731
    nan_leader = lambda x: np.concatenate([np.full((R, B, 1), np.nan), x], axis=2)  # noqa: E731
    columns = {
        "run": np.repeat(np.arange(B, dtype=np.int32), R * N),
        "time": np.tile(np.repeat(res.time, N), B),
        "vehicle": np.tile(np.arange(N, dtype=np.int32), R * B),
        "position": order(res.position),
        "speed": order(res.speed),
        "acceleration": order(res.acceleration),
        "control": order(res.control),
        "spacing_error": order(nan_leader(res.spacing_error)),
        "gap": order(nan_leader(res.gap)),
        "speed_error": order(res.speed - res.speed[:, :, :1]),
    }
    # The leader has no predecessor: its gap and spacing error are null, not NaN.
    for name in ("spacing_error", "gap"):
        columns[name] = pa.array(columns[name], mask=np.isnan(columns[name]))
    return pa.table(columns)


def links_table(output: RunOutput) -> pa.Table:
    """Per-link information age (and adaptive gains), one row per (run, time, link)."""
    res = output.result
    links = output.model.links
    R, B, E = res.age.shape
    order = lambda x: np.ascontiguousarray(np.transpose(x, (1, 0, 2))).ravel()  # noqa: E731
    columns = {
        "run": np.repeat(np.arange(B, dtype=np.int32), R * E),
        "time": np.tile(np.repeat(res.time, E), B),
        "receiver": np.tile(links.receiver.astype(np.int32), R * B),
        "sender": np.tile(links.sender.astype(np.int32), R * B),
        "age": order(res.age),
    }
    for name, values in res.link_records.items():
        columns[name] = order(values)
    return pa.table(columns)


def scenario_identity(loaded, resolved_toml: str, elapsed: float) -> dict:
    """The manifest fields every kind of run folder shares (platoon, junction, DMPC)."""
    sc = loaded.scenario
    return {
        "platoonlab_version": __version__,
        "scenario_name": sc.name,
        "description": sc.description,
        "source": loaded.source,
        "scenario_sha256": hashlib.sha256(resolved_toml.encode()).hexdigest(),
        "elapsed_seconds": round(elapsed, 4),
    }


def manifest(output: RunOutput, resolved_toml: str) -> dict:
    sc = output.loaded.scenario
    model = output.model
    network = "beacon" if isinstance(model.network, BeaconConfig) else "prescribed-delay"
    return {
        **scenario_identity(output.loaded, resolved_toml, output.elapsed),
        "seed": sc.seed,
        "runs": sc.runs,
        "run_seeds": "run b uses numpy SeedSequence(seed, spawn_key=(b, crc32(consumer)))",
        "integrator": model.integrator,
        "engine": output.result.engine,
        "dt": model.grid.dt,
        "duration": model.grid.n_steps * model.grid.dt,
        "record_period": model.grid.record_every * model.grid.dt,
        "n_vehicles": model.vehicles.n,
        "topology": sc.topology.type,
        "controller": sc.controller.type,
        "network": network,
        "backend": sc.backend.type,
        "attack_windows": attack_windows(model),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def attack_windows(model) -> list[dict]:
    """Every attack's active intervals [start, stop) within the run, for plots and reports."""
    horizon = model.grid.n_steps * model.grid.dt
    out = []
    for attack in model.attacks:
        s = attack.schedule
        if s.period is None:
            spans = [(s.start, min(s.stop, horizon))]
        else:
            starts = np.arange(s.start, min(s.stop, horizon), s.period)
            spans = [(a, min(a + s.duration, s.stop, horizon)) for a in starts]
        out.append({"type": type(attack).__name__, "targets": list(getattr(attack, "targets", ())),
                    "windows": [[float(a), float(b)] for a, b in spans if b > a]})
    return out


def write_run_folder(output: RunOutput, out_dir: Path, force: bool = False, report: bool = True) -> Path:
    """Write the complete run folder at ``out_dir`` (atomically renamed into place)."""
    with atomic_folder(out_dir, force) as tmp:
        resolved = dump(output.loaded.scenario)
        (tmp / "scenario.toml").write_text(resolved)
        (tmp / "manifest.json").write_text(json.dumps(manifest(output, resolved), indent=2) + "\n")
        metrics = compute_metrics(output.result, output.loaded.scenario.metrics.settling_band)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        pq.write_table(timeseries_table(output), tmp / "timeseries.parquet")
        pq.write_table(links_table(output), tmp / "links.parquet")
        for name, folder in output.extra_dirs.items():
            shutil.copytree(folder, tmp / name)
        if report:
            from ..report.html import write_report

            write_report(tmp)
    return Path(out_dir)
