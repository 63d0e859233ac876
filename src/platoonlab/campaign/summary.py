"""A campaign's summary: one row per point, from its units' per-run metrics.

For each scalar metric m over the n runs where it is defined (NaN runs left out; their
count is ``m_n``):

    mean, std (n - 1 in the denominator), p5, p50, p95 (linear interpolation),
    95 % confidence interval of the mean:  mean -/+ t_{0.975, n-1} * std / sqrt(n)

Rates of 0/1 outcomes (``collided``: any collision in the run; ``detected``: an attack
detected) are proportions k/n with the Wilson score interval (z = 1.96):

    centre = (k + z^2/2) / (n + z^2),  half = z sqrt(k (n - k) / n + z^2 / 4) / (n + z^2)

which stays inside [0, 1] and is not degenerate at k = 0 (where the normal interval gives
[0, 0] for any n). Detection time is summarised over the detected runs only.

Memory: one point's per-run metrics at a time (8 bytes x metrics x runs per point).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .grid import label
from .spec import Campaign

Z95 = 1.959963984540054
#: 0/1 per-run outcomes summarised as proportions with Wilson intervals: name -> summary column.
RATES = {"collided": "collision_probability", "detected": "detection_rate"}
STATS = ("mean", "std", "p5", "p50", "p95", "ci_low", "ci_high", "n")


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n (NaN for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    denom = n + z * z
    centre = (k + z * z / 2) / denom
    half = z * math.sqrt(k * (n - k) / n + z * z / 4) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def describe(values: np.ndarray) -> dict[str, float]:
    """The statistics of one metric over a point's runs (NaN runs excluded)."""
    from scipy import stats

    x = values[np.isfinite(values)]
    n = int(x.size)
    if n == 0:
        return {s: (0 if s == "n" else math.nan) for s in STATS}
    mean = float(x.mean())
    std = float(x.std(ddof=1)) if n > 1 else math.nan
    half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n)) if n > 1 else math.nan
    p5, p50, p95 = (float(q) for q in np.percentile(x, [5, 50, 95]))
    return {"mean": mean, "std": std, "p5": p5, "p50": p50, "p95": p95, "ci_low": mean - half,
            "ci_high": mean + half, "n": n}


def read_point(files: list[Path]):
    """A point's per-run metrics from its unit files, in run order (pyarrow Table)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")
    return table.sort_by("run")


def axis_columns(campaign: Campaign, p: int) -> dict:
    """The point's value of every axis: the number itself where it is one, else its label."""
    out = {}
    for axis in campaign.axes:
        value = campaign.points[p][axis.key]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in axis.values)
        out[axis.key] = float(value) if numeric else label(value)
    return out


def point_row(campaign: Campaign, p: int, table) -> dict:
    """The summary row of point ``p`` from its per-run table."""
    row = {"point": p, "label": campaign.point_label(p), **axis_columns(campaign, p), "runs": table.num_rows}
    runs = table.column("run").to_numpy()
    row["duplicated_runs"] = int(runs.size - np.unique(runs).size)
    row["missing_runs"] = int(campaign.runs - np.unique(runs).size)
    for name in table.column_names:
        if name in ("point", "run"):
            continue
        values = table.column(name).to_numpy(zero_copy_only=False).astype(float)
        if name in RATES:
            ok = values[np.isfinite(values)]
            k, n = int(np.sum(ok > 0.5)), int(ok.size)
            lo, hi = wilson(k, n)
            out = RATES[name]
            row.update({out: k / n if n else math.nan, f"{out}_low": lo, f"{out}_high": hi, f"{out}_n": n})
            continue
        for stat, value in describe(values).items():
            row[f"{name}_{stat}"] = value
    return row


def summarize(campaign: Campaign, store) -> list[dict]:
    """Every point's row (points without a finished unit are left out)."""
    rows = []
    for p in range(len(campaign.points)):
        files = store.unit_files(p)
        if files:
            rows.append(point_row(campaign, p, read_point(files)))
    return rows


def write_summary(rows: list[dict], folder: Path) -> tuple[Path, Path]:
    """summary.parquet and summary.csv (the same rows; columns missing in a row are null)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from .store import write_parquet_atomically

    names: list[str] = []
    for row in rows:
        names += [k for k in row if k not in names]
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        if all(isinstance(v, str) or v is None for v in values):
            columns[name] = pa.array(values, pa.string())
        elif all(isinstance(v, int) or v is None for v in values):
            columns[name] = pa.array(values, pa.int64())
        else:
            columns[name] = pa.array([math.nan if v is None else float(v) for v in values], pa.float64())
    table = pa.table(columns)
    folder = Path(folder)
    parquet = folder / "summary.parquet"
    write_parquet_atomically(table, parquet)
    csv = folder / "summary.csv"
    tmp = folder / ".tmp-summary.csv"
    pacsv.write_csv(table, tmp)
    tmp.replace(csv)
    return parquet, csv
