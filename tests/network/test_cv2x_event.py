"""The event level of LTE-V2X Mode 4 (network/cv2x/event.py) against the analytical model of
Gonzalez-Martin et al. (IEEE TVT 2019), implemented independently in cv2x_reference.py.

The paper's Section VI case: 4 subchannels (QPSK r 0.7, 10 RBs), 190-byte packets, 20 dBm, sensing
threshold -90.5 dBm, WINNER+ B1 with 3 dB shadowing, at two of its densities (100 and 200 vehicles/km)
and two of its rates (10 and 20 packets/s): each error type and the PDR over 0-500 m (25 m bins),
measured by the paper's mean absolute deviation (eq. 35), within 3 points; the largest deviation
of half-duplex, sensing and propagation errors within 3 points at every distance, of collisions
within 6: at 200 vehicles/km and 20 Hz the event level collides up to 5.1 points more than the model
at 300-450 m (4 runs x 8 s, benchmarks/cv2x_agreement.py; 3 points or less in the other cases), the
model's own approximation: its eq. 14-15 take the interferers as independent where sensing makes the
reuse of a resource regular (docs/network.md, "Validation").
"""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.network.cv2x.event import error_rates, highway_experiment
from platoonlab.network.cv2x.params import SidelinkMode4
from tests.network import cv2x_reference as ref


@pytest.mark.slow
@pytest.mark.parametrize("beta, lam", [(0.1, 10), (0.2, 10), (0.1, 20), (0.2, 20)])
def test_event_level_error_types_match_the_model(beta, lam):
    result = highway_experiment(SidelinkMode4(density=beta, rri=1.0 / lam), runs=2, duration=6.0, seed=11)
    measured = error_rates(result)
    model = ref.model(beta, lam, distances=result["distance"])
    assert result["counts"].sum(axis=0).min() > 20_000  # packets per bin
    for name in ("hd", "sen", "pro", "col", "pdr"):
        deviation = 100 * np.abs(measured[name] - model[name])
        assert deviation.mean() <= 3.0, (name, deviation.round(2))
        assert deviation.max() <= (6.0 if name in ("col", "pdr") else 3.0), (name, deviation.round(2))
    assert result["busy_ratio"] == pytest.approx(model["cbr"], abs=0.06)
    assert measured["col"].max() > 0.1  # the case exercises collisions
