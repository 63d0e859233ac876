"""The registry of scenario kinds (as Gymnasium registers environments): name -> "module:attr",
imported only when asked for, so listing kinds loads no kind's dependencies.

    get_kind("junction").execute(loaded)

Adding a kind: a module with a :class:`~platoonlab.kinds.contract.ScenarioKind` instance,
one line in :data:`REGISTRY`, and its built-ins in ``scenario/library``.
"""

from __future__ import annotations

import importlib

from ..core.errors import InputError
from ..scenario.kinds import DEFAULT_KIND
from .contract import COMMANDS, Execution, Requirement, ScenarioKind, check_requirements

REGISTRY: dict[str, str] = {
    "platoon": "platoonlab.platoon.kind:KIND",
    "junction": "platoonlab.junction.kind:KIND",
    "manoeuvre": "platoonlab.manoeuvres.kind:KIND",
}
_LOADED: dict[str, ScenarioKind] = {}


def kind_names() -> list[str]:
    return list(REGISTRY)


def get_kind(name: str, field: str = "kind", source: str | None = None) -> ScenarioKind:
    """The registered kind ``name``; an unknown name is InputError naming ``field``."""
    if not isinstance(name, str) or name not in REGISTRY:
        raise InputError(f"unknown kind {name!r}; expected one of {', '.join(REGISTRY)}", source=source, field=field)
    if name not in _LOADED:
        module, attr = REGISTRY[name].split(":")
        _LOADED[name] = getattr(importlib.import_module(module), attr)
    return _LOADED[name]


def kind_of(scenario) -> ScenarioKind:
    """The kind of a validated scenario."""
    return get_kind(getattr(scenario, "kind", DEFAULT_KIND))


def build(loaded):
    """The model a run of ``loaded`` would simulate, built by its kind (InputError if it cannot be)."""
    return kind_of(loaded.scenario).build(loaded)


def require_command(kind: ScenarioKind, command: str, source: str | None = None) -> None:
    """InputError (exit 2) when ``kind`` does not support ``command``."""
    if not kind.supports(command):
        able = [name for name in REGISTRY if get_kind(name).supports(command)]
        raise InputError(f"`platoonlab {command}` does not support {kind.name} scenarios (it supports: "
                         f"{', '.join(able) or 'none'})", source=source, field="kind")


__all__ = ["COMMANDS", "DEFAULT_KIND", "Execution", "REGISTRY", "Requirement", "ScenarioKind", "build",
           "check_requirements", "get_kind", "kind_names", "kind_of", "require_command"]
