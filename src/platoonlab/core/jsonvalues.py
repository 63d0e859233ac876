"""Values ready for JSON files: JSON has no inf or nan, so they are written as null, and
numpy scalars become Python numbers (certificate.json, tune.json)."""

from __future__ import annotations

import math

import numpy as np


def finite(value):
    """``value`` with every non-finite float (nested in dicts, lists, tuples) as None."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, (np.generic, np.ndarray)) and np.ndim(value) == 0:
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value
