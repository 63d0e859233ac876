"""The compiled tick: the loop of :func:`platoonlab.engine.simulate_numpy` as Numba
kernels, one module per concern (docs/engine.md):

- :mod:`.plan`      numpy draws every random number, as the reference does, per block;
- :mod:`.network`   beacons and channel decisions, prescribed delays, payload attacks;
- the built-in laws are written once, in ``platoonlab.control.*_kernels`` (plexe,
  adaptive, resilient, predictive, envelope), and inlined here; :mod:`.adaptive` sums the
  adaptive law's terms with the ZOH's saturation;
- :mod:`.laws`      the slot of controller components (a researcher's own law);
- the integrators are written once too, in ``platoonlab.vehicles.plant_kernels``;
- :mod:`.loop`      the tick itself, collisions and recording;
- :mod:`.driver`    arrays in, blocks, threads, :class:`SimResult` out.

Numba is imported only when a compiled run starts; without it the numpy loop runs.
"""

from __future__ import annotations

from ...control import plexe as _plexe
from ...control.adaptive_sync import AdaptiveSync
from ...control.predictive_detection import PredictiveResilientConsensus
from ...control.resilient import ResilientConsensus
from ...core.jitable import numba_available
from ...core.signals import signals_deferred

#: Controllers with a compiled kernel (exact types: a subclass may change ``step``).
COMPILED_CONTROLLERS = (AdaptiveSync, ResilientConsensus, PredictiveResilientConsensus, *_plexe.CONTROLLERS.values())


def has_kernel(controller) -> bool:
    """A built-in law with a kernel, or a controller component (components/controller.py)."""
    return type(controller) in COMPILED_CONTROLLERS or hasattr(type(controller), "kernel_data")


#: Integrators with a compiled kernel (rk4, the nonlinear model, runs on numpy).
COMPILED_INTEGRATORS = ("zoh", "zoh-linear", "euler", "plexe-euler", "plexe-ballistic")


def can_run(model) -> bool:
    """The compiled tick can run ``model``: a compiled controller and integrator, and
    Numba importable (every channel runs on it, the 802.11p frame level and the C-V2X
    sidelink's event level included)."""
    return has_kernel(model.controller) and model.integrator in COMPILED_INTEGRATORS and numba_available()


def simulate(model, keys, progress=None, threads: int | None = None):
    """:func:`platoonlab.engine.simulate_numpy`'s result, computed by the kernels."""
    with signals_deferred():
        from .driver import simulate as run

    return run(model, keys, progress, threads)
