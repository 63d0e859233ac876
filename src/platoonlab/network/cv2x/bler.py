"""Block error rate of a 190-byte packet against its SINR (docs/network.md, "C-V2X BLER").

LTE's curves are those the paper uses (Gonzalez-Martin et al. 2019, Section VI, from 3GPP R1-160284,
"DMRS enhancement of V2V", relative speed 280 km/h): 1e-4 beyond 20 dB. NR's are its LDPC code's
(nr_link.py). Every curve is (SINR [dB], BLER) points, piecewise linear in dB: BLER 1 below the first
point, its last value beyond the last.
"""

from __future__ import annotations

import numpy as np

# (SINR [dB], BLER) points of each MCS.
CURVES = {
    "qpsk-r0.7": (np.array([0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0, 20.0 + 1e-6]),
                  np.array([1.0, 0.9, 0.7, 0.4, 0.13, 0.045, 0.017, 0.007, 1e-3, 1e-3, 1e-4])),
    "qpsk-r0.5": (np.array([-2.0, 0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 20.0, 20.0 + 1e-6]),
                  np.array([1.0, 0.9, 0.7, 0.3, 0.09, 0.02, 0.002, 1e-3, 1e-3, 1e-4])),
}


def bler(curve, sinr_db) -> np.ndarray:
    """P(the packet fails) at SINR ``sinr_db`` [dB] on ``curve`` = (SINR points [dB], BLER)."""
    x, y = curve
    return np.interp(np.asarray(sinr_db, dtype=float), x, y, left=1.0, right=y[-1])
