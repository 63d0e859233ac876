"""What a run will need before it starts: memory per chunk of runs and disk for its folder.

A kind states its footprint per run (:class:`Footprint`); the pipeline picks how many runs
to simulate at once so that a chunk stays within :data:`CHUNK_BYTES`, and refuses (exit 2,
before any work) a run whose single replica does not fit in memory or whose folder does not
fit on the disk, with the figures and the record-period hint.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

#: Memory one chunk of runs may take while it is simulated and turned into tables. Larger
#: chunks amortize the numpy engine's per-step overhead over more runs (200 runs of
#: lpf-trapezoid: 118 s simulating in chunks of 12, 38 s in one batch; benchmarks/README.md).
CHUNK_BYTES = 768 * 2**20
#: Tidy float columns compress to about this fraction in Parquet (measured on lpf-trapezoid:
#: benchmarks/README.md); the disk check uses a conservative value.
PARQUET_RATIO = 0.6
#: Plots and report of a run folder, whatever its size.
REPORT_BYTES = 8 * 2**20


@dataclass(frozen=True)
class Footprint:
    memory_per_run: int  # [B] recorded arrays and table building of one run
    table_bytes_per_run: int  # [B] uncompressed tidy rows of one run
    hint: str = ""  # what to change to need less (e.g. the record period)
    chunked: bool = True  # runs simulated a chunk at a time (else all held in memory together)


def gib(n: float) -> str:
    return f"{n / 2**30:.2f} GiB" if n >= 2**28 else f"{n / 2**20:.0f} MiB"


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo [B], None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def runs_per_chunk(footprint: Footprint, runs: int) -> int:
    return max(1, min(runs, CHUNK_BYTES // max(footprint.memory_per_run, 1)))


def disk_estimate(footprint: Footprint, runs: int) -> int:
    return int(footprint.table_bytes_per_run * runs * PARQUET_RATIO) + REPORT_BYTES


def check_resources(footprint: Footprint, runs: int, folder: Path | None, field: str) -> None:
    """InputError when one run cannot fit in memory, or the run folder on the disk of ``folder``."""
    memory = available_memory()
    one = footprint.memory_per_run if footprint.chunked else footprint.memory_per_run * runs
    if memory is not None and one > memory:
        what = "one run needs" if footprint.chunked else f"its {runs:,} runs (held in memory together) need"
        raise InputError(f"{what} ~{gib(one)} of memory, {gib(memory)} is available. {footprint.hint}",
                         field=field)
    if folder is None:
        return
    need = disk_estimate(footprint, runs)
    free = shutil.disk_usage(folder).free
    if need > free:
        raise InputError(f"the run folder would take ~{gib(need)} on the disk of {folder}, {gib(free)} is free. "
                         f"{footprint.hint}", field=field)


def check_disk(need: int, folder: Path, field: str) -> None:
    """InputError when ``need`` bytes do not fit on the disk where ``folder`` is (or would be made)."""
    where = Path(folder).absolute()
    while not where.exists() and where != where.parent:
        where = where.parent
    try:
        free = shutil.disk_usage(where).free
    except OSError:
        return
    if need > free:
        raise InputError(f"would take ~{gib(need)} on the disk of {where}, {gib(free)} is free "
                         "(time series: a larger --timeseries period keeps fewer rows)", field=field,
                         source=str(folder))
