"""Mean received power against distance (docs/network.md, "Path loss").

Free space with exponent alpha (Friis for alpha = 2; Veins' SimplePathlossModel):

    P_r(d) = P_t lambda^2 / (16 pi^2 d^alpha)                                  (PL-1)

Two-ray interference (Sommer, Joerer, Dressler, "On the applicability of two-ray path
loss models for vehicular network simulation", IEEE VNC 2012, eq. 3): the direct ray and
the one reflected by the ground, with antennas at height h over a ground of relative
permittivity eps_r,

    d_los = sqrt(d^2 + (h_t - h_r)^2),  d_ref = sqrt(d^2 + (h_t + h_r)^2)
    sin(theta) = (h_t + h_r) / d_ref,  cos(theta) = d / d_ref
    Gamma = (sin(theta) - sqrt(eps_r - cos^2(theta))) / (sin(theta) + sqrt(eps_r - cos^2(theta)))
    phi = 2 pi (d_ref - d_los) / lambda
    P_r(d) = P_t (lambda / (4 pi d))^2 |1 + Gamma exp(i phi)|^2                 (PL-2)

Distances below 1 m are taken as 1 m (a vehicle's antenna is never closer to another's).
"""

from __future__ import annotations

import numpy as np

from .params import Radio80211p

MIN_DISTANCE = 1.0  # [m]


def dbm_to_watt(dbm):
    return 10.0 ** ((np.asarray(dbm, dtype=float) - 30.0) / 10.0)


def watt_to_dbm(w):
    return 10.0 * np.log10(np.asarray(w, dtype=float)) + 30.0


def mean_power(radio: Radio80211p, d) -> np.ndarray:
    """P_r(d) [W] at distance d [m], before fading."""
    d = np.maximum(np.asarray(d, dtype=float), MIN_DISTANCE)
    lam = radio.wavelength
    p_t = dbm_to_watt(radio.tx_power_dbm)
    if radio.pathloss == "free-space":
        return p_t * lam**2 / (16.0 * np.pi**2 * d**radio.alpha)  # (PL-1)
    h = radio.antenna_height
    d_los = d  # equal heights: the direct ray is horizontal
    d_ref = np.sqrt(d**2 + (2.0 * h) ** 2)
    sin_t, cos_t = 2.0 * h / d_ref, d / d_ref
    root = np.sqrt(radio.epsilon_r - cos_t**2 + 0j)
    gamma = (sin_t - root) / (sin_t + root)
    phi = 2.0 * np.pi * (d_ref - d_los) / lam
    return p_t * (lam / (4.0 * np.pi * d)) ** 2 * np.abs(1.0 + gamma * np.exp(1j * phi)) ** 2  # (PL-2)
