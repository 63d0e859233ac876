"""A run folder with the DMPC's vehicle records as timeseries columns, as the run-folder
writer lays them out (one row per run, time, vehicle)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from platoonlab.run.results import write_run_folder


def write_folder(output, folder):
    write_run_folder(output, folder, report=False)
    path = folder / "timeseries.parquet"
    table = pq.read_table(path)
    for name, values in output.result.vehicle_records.items():  # (R, B, N) -> rows (run, time, vehicle)
        table = table.append_column(name, pa.array(np.ascontiguousarray(np.transpose(values, (1, 0, 2))).ravel()))
    pq.write_table(table, path)
    return folder
