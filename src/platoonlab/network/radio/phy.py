"""The 802.11p PHY at 6 Mbit/s in a 10 MHz channel (docs/network.md, "PHY").

Airtime of an OFDM frame (IEEE 802.11-2016 17.4.3, clocks halved for 10 MHz): a 32 us
preamble, an 8 us SIGNAL symbol, then data symbols of 8 us carrying N_DBPS = 48 bits each
(QPSK, rate 1/2) for the 16-bit SERVICE field, the frame and a 6-bit tail:

    T = 32 us + 8 us + 8 us ceil((16 + 8 L + 6) / 48)                          (P-1)

Error model (Pei and Henderson, "Validation of OFDM error rate model in ns-3", 2010; the
NIST model of ns-3): uncoded bit error rates

    BPSK: p = erfc(sqrt(snr)) / 2,     QPSK: p = erfc(sqrt(snr / 2)) / 2      (P-2)

the union bound of the rate-1/2, K = 7 convolutional code over its distance spectrum
(free distance 10; coefficients a_d of Frenger, Orten, Ottosson 1999)

    D = sqrt(4 p (1 - p)),   pe = min(1, 1/2 sum_d a_d D^d)                   (P-3)

and a chunk of n bits succeeds with probability (1 - pe)^n. The SIGNAL field (24 bits)
is sent at BPSK 1/2, the data (N_sym x 48 bits) at QPSK 1/2.
"""

from __future__ import annotations

import math

import numpy as np

from ...core.jitable import jitable

PREAMBLE = 32e-6  # [s]
SIGNAL = 8e-6  # [s]
SYMBOL = 8e-6  # [s]
DATA_BITS_PER_SYMBOL = 48  # 6 Mbit/s x 8 us
HEADER_BITS = 24
# (P-3): distance spectrum a_d of the rate-1/2, K = 7 code, d = 10, 12, ..., 26.
_SPECTRUM = (36.0, 211.0, 1404.0, 11633.0, 77433.0, 502690.0, 3322763.0, 21292910.0, 134365911.0)


@jitable(inline=True)
def data_symbols(frame_bytes: int) -> int:
    return -(-(16 + 8 * int(frame_bytes) + 6) // DATA_BITS_PER_SYMBOL)


@jitable(inline=True)
def airtime(frame_bytes: int) -> float:
    """(P-1) [s] of a frame of ``frame_bytes`` (MAC header and FCS included)."""
    return PREAMBLE + SIGNAL + SYMBOL * data_symbols(frame_bytes)


@jitable(inline=True)
def _coded_error(p):
    """(P-3): the decoded bit error probability for an uncoded one p (an array, or one
    number in compiled code)."""
    D2 = 4.0 * p * (1.0 - p)  # D^2
    poly = D2 * 0.0
    for i in range(len(_SPECTRUM) - 1, -1, -1):  # Horner in D^2: D^10 (a_10 + D^2 (a_12 + ...))
        poly = poly * D2 + _SPECTRUM[i]
    pe = 0.5 * D2 ** 5.0 * poly
    return np.minimum(pe, 1.0)


def chunk_success(snr, bits, modulation: str) -> np.ndarray:
    """P(a chunk of ``bits`` bits decodes) at linear SNR ``snr`` ((P-2), (P-3))."""
    from scipy.special import erfc  # here, not at import: every run imports this module, few need it

    snr = np.asarray(snr, dtype=float)
    p = 0.5 * erfc(np.sqrt(snr if modulation == "bpsk" else snr / 2.0))
    return np.where(p == 0.0, 1.0, (1.0 - _coded_error(p)) ** bits)


@jitable
def chunk_success_at(snr, bits, bpsk):
    """chunk_success for one linear SNR (the frame level's kernel; a call: inlined, its
    two branches lose a phi node, core/jitable.py); erfc is the C library's here,
    scipy's above (they may differ in the last bit)."""
    if bpsk:
        p = 0.5 * math.erfc(math.sqrt(snr))
    else:
        p = 0.5 * math.erfc(math.sqrt(snr / 2.0))
    if p == 0.0:
        return 1.0
    return (1.0 - _coded_error(p)) ** bits


def frame_success(snr, frame_bytes: int) -> np.ndarray:
    """P(SIGNAL and data decode) at a constant linear SNR."""
    bits = data_symbols(frame_bytes) * DATA_BITS_PER_SYMBOL
    return chunk_success(snr, HEADER_BITS, "bpsk") * chunk_success(snr, bits, "qpsk")
