"""The one run pipeline of every kind: execute, then write the run folder.

    DIR/scenario.toml     the resolved scenario (every default filled in)
    DIR/manifest.json     kind, scenario identity, seeds, time grid, versions + the kind's entries
    DIR/metrics.json      the kind's metrics
    DIR/NAME.parquet      the kind's tidy tables (same column names for the same things)
    DIR/plots/, report.html   drawn from the files above (:mod:`platoonlab.run.render`)

The folder appears only when complete (:func:`platoonlab.run.folders.atomic_folder`).
"""

from __future__ import annotations

import hashlib
import json
import platform
import shutil
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.errors import InputError
from ..kinds import Execution, check_requirements, kind_of, require_command
from ..scenario.load import LoadedScenario, dump
from .folders import atomic_folder
from ..core.resources import check_resources
from ..core.scale import check_scenario
from .sink import MemorySink, ParquetSink, key_columns


def execute(loaded: LoadedScenario, progress: Callable[[int, int], None] | None = None, sink=None,
            folder: Path | None = None) -> Execution:
    """Run ``loaded`` with its kind: optional packages, then memory (and the disk of
    ``folder``) checked first. Tables go to ``sink`` (default: kept in ``execution.tables``)."""
    kind = kind_of(loaded.scenario)
    require_command(kind, "run", loaded.source)
    check_requirements(kind.requirements(loaded.scenario), loaded.source)
    check_scenario(kind, loaded)  # before the build: its arrays are sized by the scenario
    footprint = kind.footprint(loaded)
    if footprint is not None:
        try:
            check_resources(footprint, loaded.scenario.runs, folder, field="runs")
        except InputError as exc:
            raise exc.located(source=loaded.source) from None
    memory = sink is None
    sink = MemorySink() if memory else sink
    execution = kind.execute(loaded, progress, sink)
    if memory:
        execution.tables = sink.tables()
    return execution


def manifest(loaded: LoadedScenario, execution: Execution, resolved_toml: str) -> dict:
    """The manifest: the identity every kind shares, then the kind's own entries."""
    sc = loaded.scenario
    sim = sc.simulation
    shared = {
        "kind": sc.kind,
        "platoonlab_version": __version__,
        "scenario_name": sc.name,
        "description": sc.description,
        "source": loaded.source,
        "scenario_sha256": hashlib.sha256(resolved_toml.encode()).hexdigest(),
        "seed": sc.seed,
        "runs": sc.runs,
        "run_seeds": "run b uses numpy SeedSequence(seed, spawn_key=(b, crc32(consumer)))",
        "dt": sim.dt,
        "duration": sim.duration,
        "record_period": sim.record_period if sim.record_period is not None else sim.dt,
    }
    tail = {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "elapsed_seconds": round(execution.elapsed, 4),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    if execution.manifest.get("backend") == "sumo":  # SUMO moved the vehicles: which SUMO
        from ..adapters.sumo.tools import sumo_versions

        tail["sumo"] = sumo_versions()
    return {**shared, **execution.manifest, **tail}


def write_table(source, path: Path) -> None:
    """A whole table, or record batches streamed one after the other, as Parquet."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if isinstance(source, pa.Table):
        pq.write_table(source, path, use_dictionary=key_columns(source.schema))
        return
    writer = None
    try:
        for batch in source:
            if writer is None:
                writer = pq.ParquetWriter(path, batch.schema, use_dictionary=key_columns(batch.schema))
            writer.write_batch(batch)
    finally:
        if writer is not None:
            writer.close()


def write_into(folder: Path, loaded: LoadedScenario, execution: Execution, report: bool = True) -> Path:
    """Write the run folder's files into ``folder`` (a partial folder of :func:`atomic_folder`)."""
    folder = Path(folder)
    resolved = dump(loaded.scenario)
    (folder / "scenario.toml").write_text(resolved, encoding="utf-8")
    (folder / "manifest.json").write_text(json.dumps(manifest(loaded, execution, resolved), indent=2) + "\n")
    (folder / "metrics.json").write_text(json.dumps(execution.metrics, indent=2) + "\n")
    for name, table in execution.tables.items():
        write_table(table, folder / f"{name}.parquet")
    for name, extra in execution.extra_dirs.items():
        shutil.copytree(extra, folder / name)
    if report:
        from .render import write_report

        write_report(folder)
    return folder


def write_run_folder(loaded: LoadedScenario, execution: Execution, out_dir: Path, force: bool = False,
                     report: bool = True) -> Path:
    """Write the complete run folder at ``out_dir`` (atomically renamed into place)."""
    with atomic_folder(out_dir, force) as tmp:
        write_into(tmp, loaded, execution, report)
    return Path(out_dir)


def run_scenario(loaded: LoadedScenario, out_dir: Path, force: bool = False, report: bool = True,
                 progress: Callable[[int, int], None] | None = None) -> tuple[Path, Execution]:
    """Execute ``loaded`` and write its run folder: (folder, execution). ``out_dir`` is
    claimed before the simulation starts, so a second run on it is refused at once; the
    tables are streamed into it while the runs are simulated."""
    with atomic_folder(out_dir, force) as tmp:
        with ParquetSink(tmp) as sink:
            execution = execute(loaded, progress, sink, folder=tmp)
        write_into(tmp, loaded, execution, report)
    return Path(out_dir), execution
