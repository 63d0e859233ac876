"""The contract of a scenario kind: what the pipeline, the CLI and the Python API ask of it.

A kind owns its schema (on the shared header of :mod:`platoonlab.scenario.header`), how a
scenario is checked and executed, which tables and metrics its run folder holds, how its
plots and report sections are drawn from those files alone, which commands it supports and
which optional packages a scenario needs. Everything else (the run folder, the page shell,
the plot style, the command line) is shared and asks the kind, never ``if kind == ...``.
"""

from __future__ import annotations

import importlib.util
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union

from ..core.errors import InputError

if TYPE_CHECKING:  # pyarrow is loaded only when a run folder is written
    import pyarrow as pa

#: A table of the run folder: a whole table, or its record batches one after the other
#: (streamed to the Parquet file, so that a long run need not be held in memory twice).
TableSource = Union["pa.Table", Iterable["pa.RecordBatch"]]

#: Every command a kind may support; ``run``, ``validate`` and ``report`` are required.
COMMANDS = ("run", "validate", "report", "compare", "certify")


@dataclass(frozen=True)
class Requirement:
    """An optional package a scenario (or command) needs, and the extra that installs it."""

    module: str  # importable name, e.g. "libsumo"
    extra: str  # platoonlab extra, e.g. "sumo"
    field: str  # the scenario field (or option) that asks for it
    why: str  # e.g. "the SUMO back-end"

    def missing(self) -> bool:
        try:
            return importlib.util.find_spec(self.module) is None
        except (ImportError, ValueError):
            return True


#: What ``backend.type = "sumo"`` needs, whatever the kind.
SUMO_BACKEND = (Requirement("libsumo", "sumo", "backend.type", "the SUMO back-end"),
                Requirement("sumo", "sumo", "backend.type", "the SUMO back-end"))


def check_requirements(requirements: Iterable[Requirement], source: str | None = None) -> None:
    """InputError (exit 2) naming the field and the install command for the first missing package."""
    from ..core.extras import install_command

    for req in requirements:
        if req.missing():
            raise InputError(f"{req.why} needs the optional package {req.module!r}: "
                             f"{install_command(req.extra)}", source=source, field=req.field)


@dataclass
class Execution:
    """What a kind's ``execute`` returns: everything its run folder is written from."""

    manifest: dict[str, Any]  # kind-specific manifest entries (the shared identity is added by the writer)
    metrics: dict[str, Any]  # metrics.json
    tables: dict[str, TableSource]  # NAME -> NAME.parquet, when kept in memory (else streamed to the sink)
    summary: list[str]  # what the terminal shows after the run
    elapsed: float  # wall time of the simulation [s]
    result: Any = None  # the in-memory result, for library users (SimResult, crossing results ...)
    extra_dirs: dict[str, Path] = field(default_factory=dict)  # folders copied into the run folder
    keep: list = field(default_factory=list, repr=False)  # owners of temporary folders
    #: One scalar per run of each per-run metric (NaN where undefined), in run order: what a
    #: campaign aggregates (:mod:`platoonlab.campaign`). Names ending in ``_time`` are [s].
    per_run: dict[str, Any] = field(default_factory=dict)


class ScenarioKind(ABC):
    """One kind of scenario. Subclasses set the class attributes and implement the methods."""

    #: ``kind = "..."`` in scenario files.
    name: str
    #: One line for `platoonlab schema --kind` and the docs.
    summary: str
    #: Subset of :data:`COMMANDS`.
    commands: frozenset[str] = frozenset({"run", "validate", "report"})
    #: Files a run folder of this kind must hold for ``report`` (beyond manifest.json).
    required_files: tuple[str, ...] = ("metrics.json", "timeseries.parquet")

    @property
    @abstractmethod
    def schema(self) -> type:
        """The pydantic model of the kind's scenario files (a ScenarioHeader subclass)."""

    def requirements(self, scenario) -> list[Requirement]:
        """Optional packages this scenario needs to run (none by default)."""
        return []

    def command_requirements(self, command: str) -> list[Requirement]:
        """Optional packages a command (e.g. certify) needs beyond the scenario's own."""
        return []

    def supports(self, command: str) -> bool:
        return command in self.commands

    @abstractmethod
    def build(self, loaded):
        """What a run would build (the kind's model), raising InputError located in the file."""

    def check(self, loaded) -> None:
        """Everything a run would refuse, refused now (``validate``)."""
        self.build(loaded)

    def vehicle_count(self, scenario) -> int | None:
        """Vehicles of one run, from the validated scenario alone (for core/scale.py's bounds,
        checked before :meth:`build`); None: the kind's runs are small whatever the scenario."""
        return None

    def footprint(self, loaded):
        """Memory and disk a run will need (a :class:`platoonlab.core.resources.Footprint`),
        or None when the kind's runs are small whatever the scenario."""
        return None

    @abstractmethod
    def execute(self, loaded, progress: Callable[[int, int], None] | None, sink,
                runs: range | None = None) -> Execution:
        """Simulate the scenario, writing its tables to ``sink`` (``sink.write(name, table)``,
        one or several batches of rows per table, only for the names ``sink.accepts``);
        ``progress(done, total)`` along the way. ``runs``: the replicas to simulate (default
        all, ``range(scenario.runs)``); run b is seeded by (seed, b) alone, so a campaign's
        chunks of runs give the numbers of one batch. ``execution.per_run`` is filled."""

    @abstractmethod
    def write_plots(self, run_dir: Path, static: bool = False, interactive: bool = True) -> list[Path]:
        """Draw the kind's plots from the run folder's files alone, into ``run_dir``: each
        figure once, by the page when it can (``interactive``: Plotly is there to draw the
        interactive ones), else as a PNG; with ``static`` also a PNG of every figure and the
        animation as a video (for papers and slides)."""

    @abstractmethod
    def report_sections(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        """The kind's :class:`platoonlab.report.page.Section` list (between Run and Plots)."""

    @abstractmethod
    def report_figures(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        """The kind's :class:`platoonlab.report.page.Figure` list, in page order."""
