"""An independent implementation of the analytical model of LTE-V2X Mode 4 of Gonzalez-Martin, Sepulcre,
Molina-Masegosa, Gozalvez, "Analytical Models of the Performance of C-V2X Mode 4 Vehicular
Communications", IEEE TVT 68(2) 2019 (arXiv 1807.06508), written from the paper's equations (numbers in
brackets) and its Section VI parameters, importing nothing of platoonlab.

It follows the paper's construction of the SINR distribution (the PDF of the received power truncated
at the sensing threshold, cross-correlated with the PDF of interference plus noise, eq. 16-17) where
platoonlab's model (network/cv2x/analytical.py) integrates over a grid of interference powers; the two
agree only if both follow the equations.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import fftconvolve
from scipy.special import erf

STEP = 0.1  # [dB]
X = np.arange(-150.0, 50.0 + STEP / 2, STEP)  # power grid [dBm]
# BLER against SINR [dB] of 190-byte packets (the paper's Fig. from 3GPP R1-160284): S = 4 -> QPSK r 0.7
# in 10 RBs, S = 2 -> QPSK r 0.5 in 12 RBs.
BLER = {4: ([0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 20.000001],
            [1, 0.9, 0.7, 0.4, 0.13, 0.045, 0.017, 0.007, 1e-3, 1e-3, 1e-3, 1e-4]),
        2: ([-2, 0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 20.000001],
            [1, 0.9, 0.7, 0.3, 0.09, 0.02, 0.002, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-4])}
RBS = {4: 10, 2: 12}


def pathloss(d):
    """WINNER+ B1 LOS at 5.91 GHz, antennas 1.5 m, never below free space; shadowing 3 dB."""
    d = np.maximum(np.abs(np.asarray(d, dtype=float)), 3.0)
    fc, h = 5.91, 1.5
    d_bp = 4 * h * h * fc * 1e9 / 3e8
    pl = np.where(d < d_bp, 22.7 * np.log10(d) + 27 + 20 * np.log10(fc),
                  40 * np.log10(d) + 7.56 - 17.3 * np.log10(h) - 17.3 * np.log10(h) + 2.7 * np.log10(fc))
    return np.maximum(pl, 20 * np.log10(d) + 46.4 + 20 * np.log10(fc / 5))


def q_above(mean_db, threshold, sigma=3.0):
    """P(N(mean, sigma) >= threshold) (eq. 10, 11)."""
    return 0.5 * (1 + erf((mean_db - threshold) / (sigma * math.sqrt(2))))


def bler(sinr, s):
    x, y = BLER[s]
    return np.interp(sinr, x, y, left=1.0, right=1e-4)


def model(beta, lam, pt=20.0, s=4, psen=-90.5, distances=np.arange(0, 501, 25.0), sigma=3.0):
    """dict of the four errors and the PDR at ``distances`` [m], and the CBR."""
    noise = -95 - 10 * math.log10(50 / RBS[s])
    d = np.asarray(distances, dtype=float)
    hd = np.full(d.shape, lam / 1000)  # (7)
    sen = 1 - q_above(pt - pathloss(d), psen, sigma)  # (10)

    def received_pdf(dist):  # PDF of the received power, zero below P_sen, integral 1
        pdf = np.exp(-0.5 * ((X - (pt - pathloss(dist))) / sigma) ** 2)
        pdf[X < psen] = 0
        return pdf / (pdf.sum() * STEP)

    pro = np.array([(received_pdf(x) * bler(X - noise, s)).sum() * STEP for x in d])  # (12, 13)
    n_lin = 10 ** (noise / 10)
    above = X > noise
    in_db = np.full(X.shape, -np.inf)
    in_db[above] = 10 * np.log10(10 ** (X[above] / 10) - n_lin)

    def interference_pdf(mean):  # PDF of I + N, I log-normal of mean `mean` [dBm] (16)
        pdf = np.zeros(X.shape)
        lin = 10 ** (X[above] / 10)
        pdf[above] = lin / ((lin - n_lin) * sigma * math.sqrt(2 * math.pi)) * np.exp(
            -(in_db[above] - mean) ** 2 / (2 * sigma ** 2))
        return pdf / (pdf.sum() * STEP)

    reach = round(1000 * beta) / beta
    r_int = np.arange(-reach, reach + 1e-9, 1 / beta)
    r_int = r_int[np.abs(r_int) > 1e-6]  # interferers' distances to the receiver
    unique, back = np.unique(np.round(np.abs(r_int), 6), return_inverse=True)
    g = np.stack([interference_pdf(pt - pathloss(x)) for x in unique])  # (U, X)
    sinr_axis = (np.arange(2 * X.size - 1) - (X.size - 1)) * STEP
    fail = bler(sinr_axis, s)
    p_int = np.zeros((d.size, r_int.size))
    for k, x in enumerate(d):
        if pro[k] >= 1:
            continue
        sinr_pdf = fftconvolve(received_pdf(x)[None, :], g[:, ::-1], axes=1)  # cross-correlation (17)
        sinr_pdf = np.maximum(sinr_pdf, 0)
        sinr_pdf /= sinr_pdf.sum(axis=1, keepdims=True)
        p_sinr = (sinr_pdf * fail).sum(axis=1)[back]
        p_int[k] = np.clip((p_sinr - pro[k]) / (1 - pro[k]), 0, 1)  # (18)

    n = s * 1000 / lam  # (28)
    nc = 0.2 * n
    lags = np.arange(-1500, 1501)
    psr = q_above(pt - pathloss(lags), psen, sigma)  # (11)

    def ne_of(s_psr):  # (29), (33)
        k = np.arange(1, int(s_psr / 2) + 1)
        return s_psr / 2 + np.maximum(1 - k / (n - s_psr / 2), 0).sum()

    s_psr = beta * psr.sum()  # (29.1)
    autocorr = np.array([np.dot(psr[: psr.size - m], psr[m:]) for m in range(psr.size)])  # (30.2)

    def col(ne, na, threshold):
        ce = autocorr / autocorr[0] * (beta * ne * autocorr[0] / s_psr - ne * ne / n) + ne * ne / n  # (30)
        cc = (n - 2 * ne + ce) * (nc / na) ** 2  # (27), (26)
        out = np.zeros(d.size)
        for k, x in enumerate(d):
            d_ti = np.abs(r_int + x)
            p_s = 1 - (1 - 1 / lam) * q_above(pt - pathloss(d_ti), threshold, sigma)  # (24)
            p_sim = p_s * cc[np.minimum(np.round(d_ti).astype(int), cc.size - 1)] / nc ** 2  # (23), (31)
            out[k] = 1 - np.prod(1 - p_sim * p_int[k])  # (14), (15)
        return out

    ne = ne_of(s_psr)
    cbr = ne / n  # (34)
    col2 = col(ne, n - ne, psen)
    alpha = 0 if cbr < 0.2 else (1 if cbr > 0.7 else 2 * cbr - 0.4)  # (22)
    col3 = np.zeros(d.size)
    if alpha < 1:  # (32), (33): the threshold raised until 20 % of the resources remain
        threshold, na = psen - STEP, 0.0
        while na < nc:
            threshold += STEP
            ne3 = ne_of(2 * beta * q_above(pt - pathloss(lags), threshold, sigma).sum())
            na = n - ne3
        col3 = col(ne3, na, threshold)
    good = (1 - hd) * (1 - sen) * (1 - pro)
    out = {"hd": hd, "sen": sen * (1 - hd), "pro": pro * (1 - hd) * (1 - sen),
           "col": good * (alpha * col2 + (1 - alpha) * col3)}  # (6.1)-(6.5), (21)
    out["pdr"] = 1 - out["hd"] - out["sen"] - out["pro"] - out["col"]  # (6)
    out["cbr"] = cbr
    return out
