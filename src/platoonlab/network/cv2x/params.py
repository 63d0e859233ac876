"""Parameters of an LTE-V2X Mode 4 sidelink (``network.channel = { type = "cv2x", mode = "lte-mode4" }``),
and what every sensing-based SPS sidelink exposes to the engines (slot, window, resources): NR-V2X Mode 2
(network/cv2x/nr.py) is this with NR's numerology.

Defaults are those of Gonzalez-Martin, Sepulcre, Molina-Masegosa, Gozalvez, "Analytical Models of the
Performance of C-V2X Mode 4 Vehicular Communications", IEEE TVT 68(2), 2019 (arXiv 1807.06508), Section VI:
a 10 MHz channel at 5.91 GHz (50 resource blocks), 20 dBm, 190-byte packets, a sensing threshold of
-90.5 dBm, WINNER+ B1 path loss with 3 dB log-normal shadowing, noise -95 dBm in 10 MHz (9 dB noise
figure). docs/network.md lists each with its source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .bler import CURVES

# (subchannels) -> (MCS name, resource blocks of a 190-byte packet's data), the paper's Section VI.
MCS_OF_SUBCHANNELS = {4: ("qpsk-r0.7", 10), 2: ("qpsk-r0.5", 12)}
TOTAL_RBS = 50  # resource blocks in 10 MHz
SUBFRAME = 1e-3  # [s]
# Reselection counter ranges per resource reservation interval P (3GPP TS 36.321 5.14.1.1, TS 38.321
# 5.22.1.1): [5, 15] for P >= 100 ms, else [5 x 100 / max(20, P), 15 x 100 / max(20, P)]: [10, 30] for
# 50 ms, [25, 75] for 20 ms.


@dataclass(frozen=True)
class SidelinkMode4:
    level: str = "analytical"  # "analytical" (per-link PDR(d)); the event level runs in network/cv2x/event.py
    rri: float = 0.1  # resource reservation interval = beacon period [s]
    tx_power_dbm: float = 20.0
    frequency_ghz: float = 5.91
    pathloss: str = "winner-b1"  # "winner-b1" | "highway" (TR 37.885) | "free-space"
    antenna_height: float = 1.5  # [m] (WINNER+ B1)
    shadowing_db: float = 3.0  # log-normal standard deviation [dB]
    sensing_dbm: float = -90.5  # weakest packet (and SCI) a receiver decodes [dBm]
    noise_10mhz_dbm: float = -95.0  # thermal noise in 10 MHz, 9 dB noise figure [dBm]
    subchannels: int = 4  # per subframe; one packet fills one
    density: float = 0.1  # vehicles per metre around the platoon (the model's beta) [1/m]
    keep_probability: float = 0.0  # P of keeping the resource when the counter expires [-]
    sensing_window: float = 1.0  # [s]
    min_candidates: float = 0.2  # share of the selection window left after exclusion [-]
    threshold_step_db: float = 3.0  # RSRP threshold increase while too few candidates remain [dB]

    @property
    def kind(self) -> str:
        return "cv2x"

    @property
    def mode(self) -> str:
        return "lte-mode4"

    @property
    def slot(self) -> float:
        """[s] one subframe: LTE's scheduling unit (TS 36.211 4.1)."""
        return SUBFRAME

    @property
    def window(self) -> tuple[int, int]:
        """[T1, T2] in slots after the reselection: LTE's whole next RRI (TS 36.213 14.1.1.6 with
        T1 = 1, T2 = the RRI; the subframe of the reselection itself, own, is excluded as unmonitored)."""
        return 1, self.rri_slots

    @property
    def rank_by_rssi(self) -> bool:
        """Step 3 of TS 36.213 14.1.1.6: the 20 % with the lowest S-RSSI, one of them at random."""
        return True

    @property
    def reservation_horizon(self) -> int:
        """[slots] SCIs heard this recently reserve a resource of the selection window: the last P (every
        vehicle's period is the RRI). TS 36.213 14.1.1.6 step 6 projects an SCI of subframe t_m to
        t_m + q P_step P_rsvp_RX, q = 1..Q, with Q = 1 / P_rsvp_RX (P < 100 ms) only if n - t_m <= P, else
        Q = 1: an SCI older than one period reserves a subframe already past (TS 38.214 8.1.4 step 6 alike,
        with Q from T_scal). Bounded by the sensing window (LTE's 1000 ms; NR's T0)."""
        return min(self.rri_slots, max(1, int(round(self.sensing_window / self.slot))))

    @property
    def rssi_occasions(self) -> int:
        """Occurrences of a resource in the sensing window averaged for its S-RSSI (1000 ms / RRI)."""
        return max(1, int(round(self.sensing_window / self.rri)))

    @property
    def half_duplex(self) -> float:
        """dHD (GM eq. 7): P(the receiver sends in the packet's slot) = lambda x slot."""
        return self.rate * self.slot

    @property
    def mcs(self) -> str:
        return MCS_OF_SUBCHANNELS[self.subchannels][0]

    @property
    def bler_curve(self) -> tuple:
        """(SINR [dB], BLER) points of the packet's curve (bler.py)."""
        return CURVES[self.mcs]

    @property
    def rbs(self) -> int:
        return MCS_OF_SUBCHANNELS[self.subchannels][1]

    @property
    def noise_dbm(self) -> float:
        """Noise over the packet's resource blocks [dBm]: -95 - 10 log10(50 / RBs) (the paper, Sec. VI)."""
        return self.noise_10mhz_dbm - 10.0 * math.log10(TOTAL_RBS / self.rbs)

    @property
    def rri_slots(self) -> int:
        """P: slots per resource reservation interval."""
        return int(round(self.rri / self.slot))

    @property
    def rate(self) -> float:
        """lambda: packets per second per vehicle [1/s]."""
        return 1.0 / self.rri

    @property
    def resources(self) -> int:
        """N: resources in the selection window, its slots x subchannels (GM eq. 28: one RRI's)."""
        t1, t2 = self.window
        return (t2 - t1 + 1) * self.subchannels

    @property
    def reselection(self) -> tuple[int, int]:
        ms = self.rri * 1000.0
        if ms >= 100.0 - 1e-9:
            return 5, 15
        scale = 100.0 / max(20.0, ms)
        return int(math.ceil(5 * scale - 1e-9)), int(math.floor(15 * scale + 1e-9))
