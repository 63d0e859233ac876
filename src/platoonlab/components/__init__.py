"""Components: the parts of a scenario a researcher can replace, each with one contract
and a registry keyed by the scenario's ``type`` (docs/extending.md).

- controllers: :class:`KernelController` (a law written once as a Numba-compatible
  kernel; the engine compiles it into the tick);
- metrics: :class:`Metric` (one value per run);
- loss models: :class:`LossModel` (which beacons a channel loses, in numpy, for both engines);
- :mod:`.registry`: the built-ins, installed entry points and ``type = "python"`` entries
  of every kind; :func:`load_component` imports and checks one.
"""

from __future__ import annotations

from .controller import ACCELERATION, CONTROL, LINK_INPUTS, POSITION, SPEED, ControllerContext, KernelController
from .loss import LossContext, LossModel
from .metric import Metric
from .registry import KINDS, ComponentLoadError, entries, find, load_target

__all__ = ["ACCELERATION", "CONTROL", "KINDS", "LINK_INPUTS", "POSITION", "SPEED", "ComponentLoadError", "ControllerContext",
           "KernelController", "LossContext", "LossModel", "Metric", "entries", "find", "load_component", "load_target"]

_CONTRACTS = {"controller": KernelController, "metric": Metric, "loss": LossModel}


def load_component(kind: str, target: str) -> type:
    """The component class ``target`` ("module:Class") names, checked against ``kind``'s contract."""
    cls = load_target(target)
    contract = _CONTRACTS[kind]
    if not (isinstance(cls, type) and issubclass(cls, contract)):
        raise ComponentLoadError(f"{target} is not a subclass of {contract.__module__}.{contract.__name__}")
    missing = [name for name in ("name", "Params") if not hasattr(cls, name)]
    if kind == "controller":
        missing += [name for name in ("Constants", "State") if not hasattr(cls, name)]
        if cls.command is KernelController.command:
            missing.append("command")
    if kind == "loss" and cls.delivered is LossModel.delivered:
        missing.append("delivered")
    if missing:
        raise ComponentLoadError(f"{target} does not define {', '.join(missing)} (docs/extending.md)")
    if kind == "controller":
        from .controller import check_named_at_top_level

        try:
            check_named_at_top_level(cls.Constants, target)
            check_named_at_top_level(cls.State, target)
        except TypeError as exc:
            raise ComponentLoadError(str(exc)) from None
    return cls


def resolve(kind: str, type_name: str, entry: str | None = None) -> type:
    """The component class a scenario's ``type`` (and ``entry`` for type = "python") selects."""
    if type_name == "python":
        if not entry:
            raise ComponentLoadError("entry: required with type = \"python\" (\"module:Class\")")
        return load_component(kind, entry)
    found = find(kind, type_name)
    if found is None:
        known = ", ".join(e.type for e in entries(kind))
        raise ComponentLoadError(f"unknown {kind} type {type_name!r}; registered: {known}, or \"python\" "
                                 "with entry = \"module:Class\"")
    return load_component(kind, found.target)
