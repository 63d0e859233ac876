import json
import math

import numpy as np

from platoonlab.core.jsonvalues import finite


def test_non_finite_values_become_null_and_numpy_scalars_numbers():
    value = {"a": math.inf, "b": [np.float64(np.nan), np.float64(1.5), (np.int64(3), -math.inf)], "c": "x",
             "d": np.array(2.0)}
    out = finite(value)
    assert out == {"a": None, "b": [None, 1.5, [3, None]], "c": "x", "d": 2.0}
    assert type(out["b"][2][0]) is int and type(out["d"]) is float
    json.dumps(out, allow_nan=False)  # raises on any inf or nan left
