"""Parameters of an 802.11p beacon channel (``network.channel = { type = "80211p" }``).

Defaults are PLEXE/Veins' (tx power 20 dBm, 5.89 GHz, free space alpha 2, sensitivity
-94 dBm, Nakagami m = 1.5 below 80 m and 0.75 beyond, 200-byte beacons at 6 Mbit/s in a
10 MHz channel) and ns-3's for what Veins leaves open (thermal noise of 10 MHz with a 7 dB
noise figure, -97 dBm; a 4 dB preamble-detection SNR; DCF access with AIFSN 2 and
CWmin 15). docs/network.md lists each with its source.
"""

from __future__ import annotations

from dataclasses import dataclass, field

SPEED_OF_LIGHT = 299_792_458.0  # [m/s]


@dataclass(frozen=True)
class Background:
    """A transmitter outside the platoon: it contends for and interferes on the medium."""

    x: float  # position along the road [m], the platoon's coordinate
    y: float  # lateral offset [m]
    rate: float  # frames per second [1/s]
    size: int  # frame body [bytes]


@dataclass(frozen=True)
class Radio80211p:
    level: str = "analytical"  # "analytical" | "frame"
    tx_power_dbm: float = 20.0
    frequency_ghz: float = 5.89
    pathloss: str = "free-space"  # "free-space" | "two-ray"
    alpha: float = 2.0  # free-space exponent [-]
    epsilon_r: float = 1.02  # two-ray ground relative permittivity [-]
    antenna_height: float = 1.895  # [m], both antennas (two-ray)
    # Nakagami-m bands: m_bands[i] applies from distance m_from[i] on [m]; empty = no fading.
    m_from: tuple[float, ...] = (0.0, 80.0)
    m_bands: tuple[float, ...] = (1.5, 0.75)
    sensitivity_dbm: float = -94.0
    noise_dbm: float = -97.0
    snr_threshold_db: float = 4.0
    error_model: str = "threshold"  # "threshold" (SNR >= threshold) | "nist" (Pei & Henderson's chunk model)
    beacon_bytes: int = 200  # frame body [bytes]
    mac_overhead_bytes: int = 36  # LLC/SNAP 8 + MAC header 24 + FCS 4 [bytes]
    slot: float = 13e-6  # [s]
    sifs: float = 32e-6  # [s]
    aifsn: int = 2
    cw_min: int = 15
    cca_threshold_dbm: float = -62.0  # energy detection of frames not locked on [dBm]
    background: tuple[Background, ...] = field(default_factory=tuple)

    @property
    def aifs(self) -> float:
        """AIFS = SIFS + AIFSN x slot [s] (IEEE 802.11-2016 10.22.2.4)."""
        return self.sifs + self.aifsn * self.slot

    @property
    def wavelength(self) -> float:
        return SPEED_OF_LIGHT / (self.frequency_ghz * 1e9)

    def m_at(self, d):
        """Nakagami m at distance d [m] (bands by ``m_from``)."""
        import numpy as np

        d = np.asarray(d, dtype=float)
        out = np.full(d.shape, self.m_bands[0] if self.m_bands else np.inf)
        for start, m in zip(self.m_from, self.m_bands):
            out = np.where(d >= start, m, out)
        return out
