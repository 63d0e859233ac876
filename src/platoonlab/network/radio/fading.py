"""Nakagami-m fading (docs/network.md, "Fading").

With Nakagami-m amplitude fading the received power P of a frame whose mean is Pbar is
Gamma distributed with shape m and scale Pbar / m (Nakagami 1960; Veins' NakagamiFading,
ns-3's NakagamiPropagationLossModel), so the probability that it exceeds a threshold T is

    P(P >= T) = Q(m, m T / Pbar)                                               (F-1)

with Q the regularized upper incomplete gamma function (scipy.special.gammaincc). m may
change with distance (PLEXE/Veins: 1.5 below 80 m, 0.75 beyond).
"""

from __future__ import annotations

import numpy as np

from ...core.jitable import jitable
from .params import Radio80211p


def exceed_probability(radio: Radio80211p, mean_w, threshold_w, d) -> np.ndarray:
    """(F-1): P(received power >= threshold_w) at distance d [m], mean power mean_w [W]."""
    mean_w = np.asarray(mean_w, dtype=float)
    if not radio.m_bands:  # no fading: the mean is the power
        return (mean_w >= threshold_w).astype(float)
    from scipy.special import gammaincc  # here, not at import: every run imports this module, few need it

    m = radio.m_at(d)
    return gammaincc(m, m * threshold_w / mean_w)


@jitable(inline=True)
def faded_power(m_from, m_bands, mean_w, d, rng):
    """One faded received power [W] of mean mean_w at distance d [m]: Gamma(m, mean / m),
    m of the band d falls in (``m_from``, ``m_bands``: Radio80211p's, as arrays; none: no
    fading), drawn as numpy's ``Generator.gamma`` draws it."""
    if m_bands.size == 0:
        return mean_w
    m = m_bands[0]
    for i in range(min(m_from.size, m_bands.size)):
        if d >= m_from[i]:
            m = m_bands[i]
    return rng.gamma(m, mean_w / m)
