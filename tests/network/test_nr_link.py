"""NR-V2X Mode 2's link level (network/cv2x/nr_link.py): the transport block of a 190-byte packet in one
sub-channel worked by hand from TS 38.214 8.1.3.2 / 5.1.3.2 and TS 38.212 5.2.2 / 7.2.2, the BLER curve
against the values printed in its source (5G-LENA, model/nr-eesm-t1.cc), against the normal approximation
of the finite-blocklength AWGN bound (no code of that length and rate does better), and the two levels'
interpolations of it alike."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import norm

from platoonlab.network.cv2x import kernel, nr_link
from platoonlab.network.cv2x.bler import bler
from platoonlab.network.cv2x.nr import SidelinkNrMode2


def test_transport_block_of_190_bytes_worked_by_hand():
    """10 PRBs: N'_RE = 12 x 12 - 12 = 132, 1320 - 360 (PSCCH) = 960, less the SCI-2's
    ceil(59 x 1.125 / (2 R)) rounded up to a PRB's 12: MCS 12 (R = 434/1024): 79 -> 84, N_RE = 876,
    N_info = 876 x 434/1024 x 4 = 1485.1 -> 16 floor(1485.1 / 16) = 1472 -> TBS 1480 < 1520 bits;
    MCS 13 (490/1024): 70 -> 72, N_RE = 888, N_info = 1699.7 -> 1696 -> TBS 1736. 12 PRBs: MCS 9 (QPSK,
    679/1024): 1584 - 360 - 60 = 1164, N_info = 1543.7 -> 1536 -> TBS 1544."""
    assert nr_link.pssch_res(10, 12) == 876 and nr_link.tbs(10, 12) == 1480
    assert nr_link.pssch_res(10, 13) == 888 and nr_link.tbs(10, 13) == 1736
    assert nr_link.mcs_for(1520, 10) == 13
    assert nr_link.pssch_res(12, 9) == 1164 and nr_link.tbs(12, 9) == 1544 and nr_link.mcs_for(1520, 12) == 9
    # One base-graph-2 code block: B = TBS + 16, K = 10 Z_c >= B (Z_c = 176 = 11 x 16, 160 = 5 x 32).
    assert nr_link.code_block(1736, 13) == (2, 1760)
    assert nr_link.code_block(1544, 9) == (2, 1600)


def test_curve_is_the_printed_table():
    """The curve of MCS 13 at K = 1760 is 5G-LENA's of code block 1736 (the largest simulated not above
    K), as printed in nr-eesm-t1.cc (BG TYPE 2, MCS 13, CBS 1736); BLER 0.1 between its points
    (8.61, 0.1752434) and (8.8435, 0.0246): 8.61 + 0.2335 x 0.0752434 / 0.1506434 = 8.7266 dB."""
    link = nr_link.link(190, 10)
    assert (link["mcs"], link["tbs"], link["cbs"]) == (13, 1736, 1736)
    printed = [(7.89, 0.9865385), (8.13, 0.8978873), (8.37, 0.5605727), (8.61, 0.1752434), (8.8435, 0.0246),
               (9.0791, 0.0018), (9.3147, 0.0001), (9.5502, 0.0001), (9.7858, 0.0)]
    np.testing.assert_array_equal(link["x"], [p[0] for p in printed])
    np.testing.assert_array_equal(link["y"], [p[1] for p in printed])
    curve = (link["x"], link["y"])
    assert bler(curve, 8.7266) == pytest.approx(0.1, abs=1e-4)
    assert bler(curve, 7.0) == 1.0 and bler(curve, 12.0) == 0.0
    other = nr_link.link(190, 12)  # MCS 9, CBS 1544: (5.25, 0.7581361), (5.7, 0.1079004)
    assert (other["mcs"], other["cbs"]) == (9, 1544)
    assert bler((other["x"], other["y"]), 5.7) == pytest.approx(0.1079004, abs=1e-12)


def normal_approximation_snr_db(k_bits: int, n_symbols: int, error: float) -> float:
    """The SNR at which the best code of n complex symbols carrying k bits fails with probability
    ``error`` on AWGN, by the normal approximation (Polyanskiy, Poor, Verdu, IEEE Trans. IT 2010,
    eq. 1 with the AWGN channel's capacity and dispersion, 2n real dimensions):
    k = 2n C - sqrt(2n V) Q^-1(error) + log2(2n) / 2, C = log2(1 + snr) / 2,
    V = snr (snr + 2) / (2 (snr + 1)^2) log2(e)^2."""
    n = 2 * n_symbols

    def gap(snr_db):
        s = 10 ** (snr_db / 10)
        c = 0.5 * math.log2(1 + s)
        v = s * (s + 2) / (2 * (s + 1) ** 2) * math.log2(math.e) ** 2
        return n * c - math.sqrt(n * v) * norm.isf(error) + 0.5 * math.log2(n) - k_bits

    return brentq(gap, -10.0, 30.0)


@pytest.mark.parametrize("prbs", [10, 12])
def test_curve_lies_above_the_finite_blocklength_bound(prbs):
    """No code does better than the bound: the curve's SINR at BLER 0.1 lies above the normal
    approximation for its TBS over its N_RE symbols (measured: 3.6-3.7 dB above: a practical decoder
    and 5G-LENA's link level, docs/network.md), and within 6 dB of it."""
    link = nr_link.link(190, prbs)
    at_01 = float(np.interp(0.1, link["y"][::-1], link["x"][::-1]))
    bound = normal_approximation_snr_db(link["tbs"], link["n_re"], 0.1)
    assert bound < at_01 < bound + 6.0, (bound, at_01)


def test_threshold_rises_with_the_mcs():
    """At one code block size (1544 bits) the SINR of BLER 0.1 rises with the MCS's spectral efficiency
    (TS 38.214 Table 5.1.3.1-1), QPSK through 16QAM."""
    at_01 = [float(np.interp(0.1, y[::-1], x[::-1])) for (mcs, cbs), (x, y) in sorted(nr_link.tables().items())
             if cbs == 1544]
    assert len(at_01) >= 15 and (np.diff(at_01) > 0.2).all(), np.round(at_01, 2)


def test_both_levels_read_the_same_curve():
    """The event level's scalar interpolation (kernel.bler_at) equals the analytical level's (bler.bler)
    on NR's curve, beyond its ends included (1 below, its last value above)."""
    radio = SidelinkNrMode2()
    p = kernel.params_of(radio)
    grid = np.arange(5.0, 12.0, 0.013)
    expected = bler(radio.bler_curve, grid)
    measured = np.array([kernel.bler_at(p, s) for s in grid])  # plain Python: the compiled one's source
    np.testing.assert_allclose(measured, expected, rtol=0, atol=1e-15)
    assert radio.mcs == "nr-mcs13" and expected[0] == 1.0 and expected[-1] == 0.0
