"""The longitudinal laws a manoeuvre run selects from, per vehicle and step (docs/manoeuvres.md, "Laws").

The PLEXE formulas themselves exist once, in control/plexe_kernels.py (``cacc_value``,
``acc_value``, ``cruise_value``; docs/engine.md, "Written once"): the fixed platoon's
controllers apply them to fixed links, the manoeuvre tick (tick.command) to each
vehicle with the neighbours its formation names. Here: their constants.
"""

from __future__ import annotations

import numpy as np

from .setup import Laws


def cacc_gains(p: Laws) -> tuple[float, float, float, float, float]:
    """alpha1..alpha5 of Rajamani eq. 7.39 (docs/plexe.md)."""
    root = np.sqrt(p.xi * p.xi - 1.0)
    return tuple(float(a) for a in (1.0 - p.c1, p.c1, -(2.0 * p.xi - p.c1 * (p.xi + root)) * p.omega_n,
                                    -(p.xi + root) * p.omega_n * p.c1, -p.omega_n * p.omega_n))
