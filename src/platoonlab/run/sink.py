"""Where a kind's tables go while it runs: streamed into Parquet files batch by batch (the
run pipeline), or kept in memory (the Python API). A kind that simulates in chunks of runs
writes each chunk's rows as soon as they exist, so a run's memory does not grow with runs."""

from __future__ import annotations

from pathlib import Path

from ..core.signals import signals_deferred


def key_columns(schema) -> list[str]:
    """Columns worth dictionary-encoding: integer and text keys (run, vehicle, route ...).
    Float columns have millions of distinct values: encoding them as dictionaries doubles
    the write time for nothing (measured: benchmarks/README.md)."""
    import pyarrow as pa

    return [f.name for f in schema if pa.types.is_integer(f.type) or pa.types.is_string(f.type)]


class ParquetSink:
    """One Parquet file per table name in ``folder``, appended to batch after batch."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self._writers: dict = {}
        self.rows: dict[str, int] = {}

    def accepts(self, name: str) -> bool:
        return True

    def write(self, name: str, table) -> None:
        with signals_deferred():
            import pyarrow.parquet as pq

        writer = self._writers.get(name)
        if writer is None:
            writer = self._writers[name] = pq.ParquetWriter(self.folder / f"{name}.parquet", table.schema,
                                                            use_dictionary=key_columns(table.schema))
        writer.write_table(table)
        self.rows[name] = self.rows.get(name, 0) + table.num_rows

    def close(self) -> None:
        writers, self._writers = self._writers, {}
        for writer in writers.values():
            writer.close()

    def __enter__(self) -> "ParquetSink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class MemorySink:
    """The tables in memory, for library users (``pl.execute``)."""

    def __init__(self):
        self._parts: dict[str, list] = {}

    def accepts(self, name: str) -> bool:
        return True

    def write(self, name: str, table) -> None:
        self._parts.setdefault(name, []).append(table)

    def tables(self) -> dict:
        import pyarrow as pa

        return {name: parts[0] if len(parts) == 1 else pa.concat_tables(parts) for name, parts in self._parts.items()}

    def close(self) -> None:
        pass


class DiscardSink:
    """No tables: a campaign that keeps per-run metrics only (the kind skips building them)."""

    def accepts(self, name: str) -> bool:
        return False

    def write(self, name: str, table) -> None:
        raise AssertionError(f"table {name!r} written to a sink that accepts none")

    def close(self) -> None:
        pass
