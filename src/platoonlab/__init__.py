"""platoonlab: design, simulate, certify and attack-test cooperative driving controllers.

Public API (explicit re-exports; importing platoonlab has no side effects and loads no
plotting, solver or SUMO library).
"""

from ._version import __version__
from .core.engine import Model, SimResult, simulate
from .core.errors import InputError, PlatoonlabError
from .core.rng import RunKey, run_keys
from .kinds import build as build_model
from .kinds import get_kind, kind_names
from .run.pipeline import execute, run_scenario
from .scenario.load import load

__all__ = [
    "__version__",
    "InputError",
    "Model",
    "PlatoonlabError",
    "RunKey",
    "SimResult",
    "build_model",
    "execute",
    "get_kind",
    "kind_names",
    "load",
    "run_keys",
    "run_scenario",
    "simulate",
]
