"""The engines: the compiled tick (:mod:`platoonlab.engine.compiled`, Numba) and the numpy
loop (:mod:`platoonlab.engine.numpy_loop`), one specification (docs/engine.md).
:func:`simulate` picks one (``Model.engine``) and records which ran in ``SimResult.engine``.
"""

from __future__ import annotations

from typing import Callable

from ..core.model import Model, SimResult
from ..core.rng import RunKey
from .numpy_loop import simulate_numpy


def simulate(model: Model, keys: list[RunKey], progress: Callable[[int], None] | None = None,
             plant=None) -> SimResult:
    """Run the scenario for every replica in ``keys`` on the engine ``model.engine`` asks for.

    The compiled tick runs when asked for and able to: Numba is importable, the
    controller has a compiled kernel (a user's Python controller has none) and no
    ``plant`` replaces the integrator. Otherwise the numpy loop runs; Numba missing is
    said once as a warning. ``result.engine`` records which ran.
    """
    if model.engine == "compiled" and plant is None:
        from . import compiled

        if compiled.can_run(model):
            return compiled.simulate(model, keys, progress)
    return simulate_numpy(model, keys, progress, plant)
