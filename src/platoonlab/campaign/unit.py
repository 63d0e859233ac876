"""One work unit, run wherever a worker is: a point's scenario and a chunk of its runs in,
the runs' metrics (and, when asked, their time series) out as Arrow tables.

Everything a worker needs travels in the :class:`UnitTask` (the point's scenario data, not a
path to it), so a Dask worker on another machine needs only platoonlab and the data files
the scenario names (traces) at the same path.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The compiled tick's threads per worker: a campaign's parallelism is its units, one per core.
THREADS_VARIABLE = "PLATOONLAB_THREADS"


@dataclass(frozen=True)
class UnitTask:
    name: str  # the unit's file stem
    point: int
    first: int
    stop: int
    data: dict  # the point's scenario data (validated again by the worker)
    source: str
    base_dir: str
    timeseries_period: float | None


@dataclass
class UnitOutput:
    name: str
    metrics: object  # pyarrow.Table: point, run, then one column per per-run metric
    timeseries: dict  # table name -> pyarrow.Table (empty unless asked)
    elapsed: float  # the worker's wall time for the unit [s]
    worker: str  # host:pid


class _KeepEvery:
    """The sink of a unit that keeps time series: every table's rows at multiples of ``period``."""

    TABLES = ("timeseries", "links")

    def __init__(self, period: float | None):
        self.period = period
        self.tables: dict[str, list] = {}

    def accepts(self, name: str) -> bool:
        return self.period is not None and name in self.TABLES

    def write(self, name: str, table) -> None:
        import pyarrow.compute as pc

        k = pc.round(pc.divide(table["time"], self.period))
        on_grid = pc.less_equal(pc.abs(pc.subtract(table["time"], pc.multiply(k, self.period))), 1e-9)
        self.tables.setdefault(name, []).append(table.filter(on_grid))

    def close(self) -> None:
        pass


def run_unit(task: UnitTask) -> UnitOutput:
    """Simulate runs [first, stop) of the task's point (a top-level function: picklable)."""
    import socket

    import pyarrow as pa

    from ..kinds import get_kind
    from ..scenario.load import LoadedScenario, validate

    os.environ.setdefault(THREADS_VARIABLE, "1")
    start = time.perf_counter()
    scenario = validate(task.data, task.source)
    loaded = LoadedScenario(scenario=scenario, source=task.source, base_dir=Path(task.base_dir))
    kind = get_kind(scenario.kind)
    sink = _KeepEvery(task.timeseries_period)
    execution = kind.execute(loaded, None, sink, range(task.first, task.stop))
    n = task.stop - task.first
    columns = {"point": np.full(n, task.point, dtype=np.int32), "run": np.arange(task.first, task.stop, dtype=np.int32)}
    for name, values in sorted(execution.per_run.items()):
        columns[name] = np.asarray(values, dtype=float)
    series = {}
    for name, parts in sink.tables.items():
        table = pa.concat_tables(parts)
        series[name] = table.append_column("point", pa.array(np.full(table.num_rows, task.point, dtype=np.int32)))
    return UnitOutput(task.name, pa.table(columns), series, time.perf_counter() - start,
                      f"{socket.gethostname()}:{os.getpid()}")
