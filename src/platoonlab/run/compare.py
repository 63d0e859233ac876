"""Several controllers on one scenario: one run folder each, a table and overlaid plots.

Every variant is the scenario with its ``[controller]`` table replaced: PLEXE controllers
keep the scenario's shared PLEXE parameters (e.g. ``cc_desired_speed``) and drop the
spacing policy (they define their own); ``"scenario"`` is the scenario's own controller.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Callable

from ..core.errors import InputError
from ..scenario.load import LoadedScenario, validate
from ..scenario.schema import PlexeSpec
from .folders import atomic_folder
from .pipeline import execute, write_run_folder

PLEXE_TYPES = ("acc", "cacc", "ploeg", "flatbed", "consensus")


def variant(loaded: LoadedScenario, controller: str) -> LoadedScenario:
    """The scenario with ``controller`` in place of its own."""
    if controller == "scenario":
        return loaded
    if controller not in PLEXE_TYPES:
        raise InputError(f"unknown controller {controller!r}; expected scenario or one of {', '.join(PLEXE_TYPES)}",
                         field="--controller")
    data = loaded.scenario.model_dump(mode="json", exclude_none=True)
    shared = {k: v for k, v in data["controller"].items() if k != "type"} if isinstance(
        loaded.scenario.controller, PlexeSpec) else {}
    data = copy.deepcopy(data)
    data["controller"] = {**shared, "type": controller}
    data.pop("spacing", None)
    data["name"] = f"{loaded.scenario.name}-{controller}"
    return LoadedScenario(validate(data, loaded.source), loaded.source, loaded.base_dir)


def compare(loaded: LoadedScenario, controllers: list[str], out_dir: Path, force: bool = False,
            progress: Callable[[str], None] | None = None) -> Path:
    """Run every variant, write ``out_dir`` (atomically) and return it; ``progress(name)`` as
    each controller starts, ``progress("report")`` as the comparison page is drawn."""
    if not controllers:
        raise InputError("give at least one --controller", field="--controller")
    variants = {c: variant(loaded, c) for c in controllers}  # validate all before running any
    with atomic_folder(out_dir, force) as tmp:
        outputs = {}
        table = {}
        for name, scenario in variants.items():
            if progress:
                progress(name)
            execution = execute(scenario)
            outputs[name] = execution.result
            write_run_folder(scenario, execution, tmp / "runs" / name)
            table[name] = execution.metrics["overall"]
        (tmp / "compare.json").write_text(json.dumps({"scenario": loaded.scenario.name, "metrics": table},
                                                     indent=2) + "\n")
        from ..report.compare import write_compare_report

        if progress:
            progress("report")
        write_compare_report(tmp, loaded.scenario.name, table, outputs)
    return Path(out_dir)
