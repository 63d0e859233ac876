"""Time series from CSV files (``time,<value>``), checked with one-line errors."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .errors import InputError


def read_series(path: str | Path, value: str, *, field: str, nonnegative: bool = False):
    """Return (time [s], values) from a CSV with columns ``time`` and ``value``.

    '#' lines are comments. Missing cells, non-numbers, fewer than two rows, and a time
    column that is not strictly increasing raise :class:`InputError` naming the file,
    the column and the row (its line number in the file). ``field`` names the scenario
    field that pointed here.
    """
    path = Path(path)
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"cannot read {value} trace {src}: {exc.strerror or exc}", field=field) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not a UTF-8 text file (byte {exc.start})", source=src) from None
    # keep each row's line number in the file, so that errors point at the right line
    numbered = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
                if line.strip() and not line.lstrip().startswith("#")]
    rows = list(csv.reader([line for _, line in numbered]))
    if not rows:
        raise InputError(f"empty file: needs a header 'time,{value}' and at least two rows", source=src)
    header = [h.strip() for h in rows[0]]
    for column in ("time", value):
        if column not in header:
            raise InputError(f"missing column {column!r} (header is {','.join(header)!r})", source=src, field=column)
    columns = {"time": header.index("time"), value: header.index(value)}
    data: dict[str, list[float]] = {"time": [], value: []}
    line_nos = [n for n, _ in numbered[1:]]
    for line_no, row in zip(line_nos, rows[1:]):
        for column, idx in columns.items():
            cell = row[idx].strip() if idx < len(row) else ""
            if cell == "":
                raise InputError(f"row {line_no}: missing value", source=src, field=column)
            try:
                number = float(cell)
            except ValueError:
                raise InputError(f"row {line_no}: not a number: {cell!r}", source=src, field=column) from None
            if not np.isfinite(number):
                raise InputError(f"row {line_no}: not finite: {cell!r}", source=src, field=column)
            data[column].append(number)
    t, x = np.asarray(data["time"]), np.asarray(data[value])
    if t.size < 2:
        raise InputError("needs at least two rows", source=src, field="time")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise InputError(f"row {line_nos[bad[0] + 1]}: time is not strictly increasing", source=src, field="time")
    if nonnegative and np.any(x < 0):
        raise InputError(f"row {line_nos[np.flatnonzero(x < 0)[0]]}: must be >= 0", source=src, field=value)
    return t, x
