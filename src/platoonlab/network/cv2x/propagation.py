"""Path loss [dB] of the sidelink and its log-normal shadowing (docs/network.md, "C-V2X propagation").

WINNER+ B1, line of sight (WINNER+ D5.3 Table 4-4, as the paper uses it), antennas at h = 1.5 m, breakpoint
d_BP = 4 h_t h_r f_c / c, never below free space:

    PL = 22.7 log10(d) + 27 + 20 log10(f_c / GHz)                                   d < d_BP    (C-1)
    PL = 40 log10(d) + 7.56 - 17.3 log10(h_t) - 17.3 log10(h_r) + 2.7 log10(f_c / GHz)  d >= d_BP
    PL_free = 20 log10(d) + 46.4 + 20 log10(f_c / 5 GHz)

3GPP TR 37.885 Table 6.2.1-1, highway, line of sight (d in m, f_c in GHz), shadowing 3 dB:

    PL = 32.4 + 20 log10(d) + 20 log10(f_c)                                                     (C-2)

Free space as the 802.11p model's (PL-1), from network/radio/pathloss.py. Distances below 3 m are 3 m.
The received power in dBm is P_t - PL(d) + X, X ~ N(0, sigma^2) (sigma = ``shadowing_db``), drawn per
packet and receiver.
"""

from __future__ import annotations

import numpy as np

from ..radio.pathloss import free_space
from ..radio.params import SPEED_OF_LIGHT
from .params import SidelinkMode4

MIN_DISTANCE = 3.0  # [m]


def pathloss_db(radio: SidelinkMode4, d) -> np.ndarray:
    """PL(d) [dB] at distances d [m]."""
    d = np.maximum(np.abs(np.asarray(d, dtype=float)), MIN_DISTANCE)
    f = radio.frequency_ghz
    if radio.pathloss == "highway":
        return 32.4 + 20.0 * np.log10(d) + 20.0 * np.log10(f)
    if radio.pathloss == "free-space":
        wavelength = SPEED_OF_LIGHT / (f * 1e9)
        return -10.0 * np.log10(free_space(1.0, wavelength, 2.0, d))
    h = radio.antenna_height
    breakpoint = 4.0 * h * h * f * 1e9 / 3e8  # the paper's c = 3e8 m/s
    near = 22.7 * np.log10(d) + 27.0 + 20.0 * np.log10(f)
    far = 40.0 * np.log10(d) + 7.56 - 2 * 17.3 * np.log10(h) + 2.7 * np.log10(f)
    free = 20.0 * np.log10(d) + 46.4 + 20.0 * np.log10(f / 5.0)
    return np.maximum(np.where(d < breakpoint, near, far), free)


def mean_rx_dbm(radio: SidelinkMode4, d) -> np.ndarray:
    """P_t - PL(d) [dBm]: the received power before shadowing."""
    return radio.tx_power_dbm - pathloss_db(radio, d)
