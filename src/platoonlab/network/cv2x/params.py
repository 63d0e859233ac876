"""Parameters of an LTE-V2X Mode 4 sidelink (``network.channel = { type = "cv2x", mode = "lte-mode4" }``).

Defaults are those of Gonzalez-Martin, Sepulcre, Molina-Masegosa, Gozalvez, "Analytical Models of the
Performance of C-V2X Mode 4 Vehicular Communications", IEEE TVT 68(2), 2019 (arXiv 1807.06508), Section VI:
a 10 MHz channel at 5.91 GHz (50 resource blocks), 20 dBm, 190-byte packets, a sensing threshold of
-90.5 dBm, WINNER+ B1 path loss with 3 dB log-normal shadowing, noise -95 dBm in 10 MHz (9 dB noise
figure). docs/network.md lists each with its source.
"""

from __future__ import annotations

from dataclasses import dataclass

# (subchannels) -> (MCS name, resource blocks of a 190-byte packet's data), the paper's Section VI.
MCS_OF_SUBCHANNELS = {4: ("qpsk-r0.7", 10), 2: ("qpsk-r0.5", 12)}
TOTAL_RBS = 50  # resource blocks in 10 MHz
SUBFRAME = 1e-3  # [s]
# Reselection counter ranges per resource reservation interval (3GPP TS 36.321 5.14.1.1):
# [5, 15] for 100 ms and longer, [10, 30] for 50 ms, [25, 75] for 20 ms.
RESELECTION = {20: (25, 75), 50: (10, 30)}
RESELECTION_DEFAULT = (5, 15)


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
    def mcs(self) -> str:
        return MCS_OF_SUBCHANNELS[self.subchannels][0]

    @property
    def rbs(self) -> int:
        return MCS_OF_SUBCHANNELS[self.subchannels][1]

    @property
    def noise_dbm(self) -> float:
        """Noise over the packet's resource blocks [dBm]: -95 - 10 log10(50 / RBs) (the paper, Sec. VI)."""
        import math

        return self.noise_10mhz_dbm - 10.0 * math.log10(TOTAL_RBS / self.rbs)

    @property
    def rri_subframes(self) -> int:
        return int(round(self.rri / SUBFRAME))

    @property
    def rate(self) -> float:
        """lambda: packets per second per vehicle [1/s]."""
        return 1.0 / self.rri

    @property
    def resources(self) -> int:
        """N: resources in a selection window of one RRI, subframes x subchannels (eq. 28)."""
        return self.rri_subframes * self.subchannels

    @property
    def reselection(self) -> tuple[int, int]:
        return RESELECTION.get(self.rri_subframes, RESELECTION_DEFAULT)
