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

from ...core.jitable import jitable
from .params import Radio80211p

MIN_DISTANCE = 1.0  # [m]


def dbm_to_watt(dbm):
    return 10.0 ** ((np.asarray(dbm, dtype=float) - 30.0) / 10.0)


def watt_to_dbm(w):
    return 10.0 * np.log10(np.asarray(w, dtype=float)) + 30.0


def mean_power(radio: Radio80211p, d) -> np.ndarray:
    """P_r(d) [W] at distances d [m], before fading (the analytical level's tables)."""
    d = np.maximum(np.asarray(d, dtype=float), MIN_DISTANCE)
    p_t = dbm_to_watt(radio.tx_power_dbm)
    if radio.pathloss == "free-space":
        return free_space(p_t, radio.wavelength, radio.alpha, d)
    return two_ray(p_t, radio.wavelength, radio.epsilon_r, radio.antenna_height, d)


@jitable(inline=True)
def mean_power_at(phy, d):
    """P_r(d) [W] at one distance d [m] (the frame level's kernel; ``phy``: medium.Phy)."""
    d = max(d, MIN_DISTANCE)
    if phy.two_ray:
        return two_ray(phy.p_t, phy.wavelength, phy.epsilon_r, phy.antenna_height, d)
    return free_space(phy.p_t, phy.wavelength, phy.alpha, d)


# The two laws, for arrays (numpy) and for one distance (compiled) alike: d >= MIN_DISTANCE.
@jitable(inline=True)
def free_space(p_t, wavelength, alpha, d):
    """(PL-1). d * d for alpha 2, as numpy evaluates d ** 2.0 on an array."""
    if alpha == 2.0:
        spread = d * d
    else:
        spread = d ** alpha
    return p_t * wavelength ** 2.0 / (16.0 * np.pi ** 2.0 * spread)


@jitable(inline=True)
def two_ray(p_t, wavelength, epsilon_r, h, d):
    """(PL-2), antennas at equal heights h: the direct ray is horizontal."""
    d_los = d
    d_ref = np.sqrt(d ** 2 + (2.0 * h) ** 2)
    sin_t, cos_t = 2.0 * h / d_ref, d / d_ref
    root = np.sqrt(epsilon_r - cos_t ** 2 + 0j)
    gamma = (sin_t - root) / (sin_t + root)
    phi = 2.0 * np.pi * (d_ref - d_los) / wavelength
    return p_t * (wavelength / (4.0 * np.pi * d)) ** 2 * np.abs(1.0 + gamma * np.exp(1j * phi)) ** 2
