"""Registries of components, one per kind, keyed by the scenario's ``type``.

Three sources, in this order of precedence:

1. the built-ins, listed here as ``"module:attr"`` (imported only when asked for);
2. installed distributions' Python entry points, one group per kind
   (``platoonlab.controllers``, ``platoonlab.metrics`` ...: :data:`KINDS`), e.g. in a
   package's pyproject.toml::

       [project.entry-points."platoonlab.controllers"]
       milanes-cacc = "platoonlab_examples.milanes:MilanesCacc"

3. a scenario naming one directly: ``controller = { type = "python", entry =
   "mypkg.laws:MyLaw", params = { ... } }``.

A built-in's name cannot be taken by an entry point (the built-in wins, and ``platoonlab
list --components`` says so).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata


@dataclass(frozen=True)
class ComponentKind:
    name: str  # "controller"
    group: str  # the entry-point group
    field: str  # where a scenario names one
    contract: str  # the class or protocol a component of this kind implements
    open: bool  # third-party components of this kind can run (else: built-ins only, so far)


KINDS = {kind.name: kind for kind in (
    ComponentKind("controller", "platoonlab.controllers", "controller", "platoonlab.components.KernelController",
                  True),
    ComponentKind("metric", "platoonlab.metrics", "metrics.extra", "platoonlab.components.Metric", True),
    ComponentKind("spacing", "platoonlab.spacing", "spacing", "scenario schema", False),
    ComponentKind("leader", "platoonlab.leaders", "leader", "scenario schema", False),
    ComponentKind("latency", "platoonlab.latency", "network.latency", "scenario schema", False),
    ComponentKind("loss", "platoonlab.loss", "network.loss", "platoonlab.components.LossModel", True),
    ComponentKind("channel", "platoonlab.channels", "network.channel", "scenario schema", False),
    ComponentKind("detector", "platoonlab.detectors", "controller.detector", "scenario schema", False),
    ComponentKind("attack", "platoonlab.attacks", "attacks", "scenario schema", False),
    ComponentKind("plant", "platoonlab.plants", "simulation.integrator", "scenario schema", False),
)}


@dataclass(frozen=True)
class Entry:
    kind: str
    type: str  # the scenario's type
    target: str  # "module:attr"
    origin: str  # "built-in", or the distribution that registers it
    summary: str = ""
    engine: str = "compiled"  # where it runs: "compiled", "numpy"


# The built-ins: what each kind's `type` selects. Controllers are built by
# scenario/build.py from their schema (scenario/schema.py).
_B = "built-in"
BUILTINS: dict[str, list[Entry]] = {
    "controller": [
        Entry("controller", "adaptive-sync", "platoonlab.control.adaptive_sync:AdaptiveSync", _B,
              "adaptive synchronization (Petrillo 2018, Theorem 1)"),
        Entry("controller", "linear-consensus", "platoonlab.control.adaptive_sync:AdaptiveSync", _B,
              "the same law with fixed gains"),
        Entry("controller", "acc", "platoonlab.control.plexe:Acc", _B, "ACC of SUMO's CC model (Rajamani eq. 6.18)"),
        Entry("controller", "cacc", "platoonlab.control.plexe:Cacc", _B, "CACC of SUMO's CC model (Rajamani eq. 7.39)"),
        Entry("controller", "ploeg", "platoonlab.control.plexe:Ploeg", _B, "PLOEG (Ploeg et al. 2011)"),
        Entry("controller", "flatbed", "platoonlab.control.plexe:Flatbed", _B, "FLATBED of SUMO's CC model"),
        Entry("controller", "consensus", "platoonlab.control.plexe:Consensus", _B,
              "CONSENSUS (Santini et al. 2017)"),
        Entry("controller", "resilient-consensus", "platoonlab.control.resilient:ResilientConsensus", _B,
              "resilient consensus with collaborative detection (Petrillo 2018, Algorithm 1)"),
        Entry("controller", "dmpc", "platoonlab.control.dmpc.controller:DmpcController", _B,
              "distributed MPC (Yan et al. 2020)", "numpy"),
    ],
    "metric": [],
    "spacing": [Entry("spacing", t, "platoonlab.control.spacing:SpacingPolicy", _B, s) for t, s in (
        ("constant-distance", "s_i = s0"), ("constant-headway", "s_i = s0 + h v_i"))],
    "leader": [Entry("leader", t, "platoonlab.vehicles.profiles", _B) for t in (
        "constant", "trapezoid", "sinusoid", "braking", "trace", "wltc")],
    "latency": [Entry("latency", t, "platoonlab.network.channel", _B) for t in ("constant", "uniform", "trace")],
    "loss": [Entry("loss", t, "platoonlab.network.channel", _B) for t in ("none", "bernoulli", "gilbert-elliott")],
    "channel": [Entry("channel", "80211p", "platoonlab.network.radio", _B, "IEEE 802.11p: analytical level"),
                Entry("channel", "80211p-frame", "platoonlab.network.radio.frame", _B,
                      "IEEE 802.11p: frame level (event model of the medium)", "numpy"),
                Entry("channel", "cv2x", "platoonlab.network.cv2x", _B,
                      "LTE-V2X Mode 4 / NR-V2X Mode 2 sidelink: analytical level (Gonzalez-Martin et al. 2019)"),
                Entry("channel", "cv2x-event", "platoonlab.network.cv2x.platoon", _B,
                      "LTE-V2X Mode 4 / NR-V2X Mode 2 sidelink: event level (SB-SPS slot by slot)", "numpy"),
                Entry("channel", "cellular-uu", "platoonlab.network.cellular", _B,
                      "4G/5G through the base station: grant, HARQ, core, queue, downlink")],
    "detector": [Entry("detector", "seed", "platoonlab.control.resilient", _B, "Algorithm 1 as printed"),
                 Entry("detector", "predictive", "platoonlab.control.predictive_detection", _B,
                       "each neighbour's beacons against its own lag model")],
    "attack": [Entry("attack", t, "platoonlab.attacks", _B) for t in (
        "falsification", "replay", "spoofing", "dos", "burst", "delay-injection")],
    "plant": [Entry("plant", t, "platoonlab.vehicles.dynamics", _B) for t in (
        "zoh", "zoh-linear", "euler", "plexe-euler", "plexe-ballistic")]
    + [Entry("plant", "rk4", "platoonlab.vehicles.nonlinear", _B, "nonlinear longitudinal model", "numpy")],
}


@lru_cache(maxsize=None)
def installed(kind: str) -> tuple[Entry, ...]:
    """The components of ``kind`` that installed distributions register (entry points)."""
    found = []
    for point in metadata.entry_points(group=KINDS[kind].group):
        origin = getattr(point.dist, "name", None) or "entry point"
        # A controller component runs compiled; a loss model in numpy (vectorized, for both
        # engines); a metric on the result, in Python.
        engine = {"controller": "compiled", "loss": "numpy"}.get(kind, "python")
        found.append(Entry(kind, point.name, point.value, origin, engine=engine))
    return tuple(sorted(found, key=lambda e: e.type))


def entries(kind: str) -> list[Entry]:
    """Every component of ``kind``: the built-ins, then installed ones whose names are free."""
    builtin = BUILTINS[kind]
    taken = {e.type for e in builtin}
    return builtin + [e for e in installed(kind) if e.type not in taken]


def shadowed(kind: str) -> list[Entry]:
    """Installed components whose name a built-in already has (never selected)."""
    taken = {e.type for e in BUILTINS[kind]}
    return [e for e in installed(kind) if e.type in taken]


def find(kind: str, type_name: str) -> Entry | None:
    return next((e for e in entries(kind) if e.type == type_name), None)


class ComponentLoadError(ValueError):
    """A component that cannot be imported or is not what its kind needs."""


def load_target(target: str):
    """The object named by ``"module:attr"`` (attr may be dotted)."""
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        raise ComponentLoadError(f"{target!r} is not of the form 'module:attr'")
    try:
        obj = importlib.import_module(module_name)
    except ImportError as exc:
        raise ComponentLoadError(f"cannot import {module_name!r}: {exc}") from None
    except Exception as exc:  # the user's module failed while importing
        raise ComponentLoadError(f"importing {module_name!r} failed: {type(exc).__name__}: {exc}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ComponentLoadError(f"{module_name!r} has no attribute {attr!r}") from None
    return obj
