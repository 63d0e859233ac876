"""NR-V2X Mode 2 (``network.channel = { type = "cv2x", mode = "nr-mode2" }``): what differs from LTE-V2X
Mode 4 (docs/network.md, "NR-V2X Mode 2"). The sensing-based SPS, the propagation, the errors and both
levels are Mode 4's (:mod:`.kernel`, :mod:`.analytical`), read through the properties below.

Numerology (3GPP TS 38.211 4.2 Table 4.2-1, 4.3.2; normal cyclic prefix, 14 symbols a slot):

    SCS = 15 x 2^mu kHz,   slot = 1 ms / 2^mu        mu = 0, 1, 2: 15, 30, 60 kHz, 1, 0.5, 0.25 ms  (N-1)

Resources: a slot of S sub-channels of n_subCH PRBs (sl-SubchannelSize, TS 38.331), S n_subCH at most
the carrier's N_RB (TS 38.101-1 Table 5.3.2-1); a 190-byte packet fills one sub-channel, whose noise is

    N = N_10MHz + 10 log10(n_subCH x 12 x SCS / 9 MHz)                                          (N-2)

(Mode 4's -95 - 10 log10(50 / RBs) at 15 kHz: a sub-channel twice as wide for half as long carries the
packet with half the energy), in the MCS whose transport block holds it, with that MCS's LDPC BLER curve
(nr_link.py). Resource selection (TS 38.214 8.1.4, TS 38.321 5.22.1.1):

- the selection window [n + T1, n + T2], 1 <= T1 <= T_proc,1 (Table 8.1.4-2: 3, 5, 9 slots at
  mu = 0, 1, 2), T2 at most the reservation period (the packet delay budget, here the beacon period):
  M_total = (T2 - T1 + 1) S candidate resources                                                 (N-3)
- exclusion of the slots not monitored (half-duplex) and of the resources reserved by an SCI decoded in
  the sensing window [n - T0, n) (T0 = sl-SensingWindow, 100 ms) with RSRP above Th, Th raised by 3 dB
  while fewer than X M_total remain (step 7; X = sl-xPercentage: 20, 35 or 50 %);
- the MAC picks uniformly among all that remain (no S-RSSI ranking: LTE's step 3 is gone);
- the reselection counter U{5..15} for P >= 100 ms, U{5 x 100 / max(20, P) .. 15 x 100 / max(20, P)}
  below, and sl-ProbResourceKeep, as LTE's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import nr_link
from .params import SUBFRAME, SidelinkMode4

T_PROC_1 = {15: 3, 30: 5, 60: 9}  # [slots] TS 38.214 Table 8.1.4-2
# N_RB of a channel (MHz, SCS kHz) in FR1, TS 38.101-1 Table 5.3.2-1.
N_RB = {(10, 15): 52, (10, 30): 24, (10, 60): 11, (20, 15): 106, (20, 30): 51, (20, 60): 24,
        (40, 15): 216, (40, 30): 106, (40, 60): 51}
PACKET_BYTES = 190  # the paper's packet (params.py)


@dataclass(frozen=True)
class SidelinkNrMode2(SidelinkMode4):
    subchannels: int = 2  # per slot (10 MHz at 30 kHz: 24 PRBs, two sub-channels of 10)
    sensing_window: float = 0.1  # T0 [s] (sl-SensingWindow)
    scs_khz: int = 30
    bandwidth_mhz: int = 10
    subchannel_prbs: int = 10
    t1: int = 1  # [slots]
    t2: float | None = None  # [s] the window's end after the reselection; None: the reservation period

    @property
    def mode(self) -> str:
        return "nr-mode2"

    @property
    def slot(self) -> float:
        """(N-1) [s]."""
        return SUBFRAME * 15.0 / self.scs_khz

    @property
    def window(self) -> tuple[int, int]:
        """(N-3) [T1, T2] in slots."""
        t2 = self.rri_slots if self.t2 is None else int(round(self.t2 / self.slot))
        return self.t1, t2

    @property
    def rank_by_rssi(self) -> bool:
        return False

    @property
    def mcs(self) -> str:
        """The MCS of Table 5.1.3.1-1 that carries the packet in one sub-channel (nr_link.py, L-1 to L-3)."""
        return f"nr-mcs{nr_link.link(PACKET_BYTES, self.subchannel_prbs)['mcs']}"

    @property
    def bler_curve(self) -> tuple:
        """That MCS's LDPC curve (5G-LENA's base graph 2 table, nr_link.py)."""
        link = nr_link.link(PACKET_BYTES, self.subchannel_prbs)
        return link["x"], link["y"]

    @property
    def rbs(self) -> int:
        return self.subchannel_prbs

    @property
    def noise_dbm(self) -> float:
        """(N-2) [dBm]."""
        return self.noise_10mhz_dbm + 10.0 * math.log10(self.subchannel_prbs * 12 * self.scs_khz / 9000.0)


def fitting_subchannels(bandwidth_mhz: int, scs_khz: int, prbs: int) -> int:
    """The most sub-channels of ``prbs`` PRBs the carrier holds."""
    return N_RB[(bandwidth_mhz, scs_khz)] // prbs


def problem(radio: SidelinkNrMode2) -> tuple[str, str] | None:
    """(field, message) of the first parameter NR's tables do not allow, else None (the carrier,
    (bandwidth, SCS), one of N_RB's)."""
    n_rb = N_RB[(radio.bandwidth_mhz, radio.scs_khz)]
    if radio.subchannels * radio.subchannel_prbs > n_rb:
        return "subchannels", (f"{radio.subchannels} sub-channels of {radio.subchannel_prbs} PRBs need "
                               f"{radio.subchannels * radio.subchannel_prbs} PRBs; {radio.bandwidth_mhz} MHz at "
                               f"{radio.scs_khz} kHz has {n_rb} (TS 38.101-1 Table 5.3.2-1)")
    if not 1 <= radio.t1 <= T_PROC_1[radio.scs_khz]:
        return "t1", f"must be 1 to T_proc,1 = {T_PROC_1[radio.scs_khz]} slots at {radio.scs_khz} kHz (TS 38.214)"
    t1, t2 = radio.window
    if radio.t2 is not None and not (t1 < t2 <= radio.rri_slots):
        return "t2", (f"{radio.t2:g} s: the window [n + T1, n + T2] must end after T1 ({t1} slots) and within "
                      f"the reservation period ({radio.rri:g} s)")
    monitored = (t2 - t1 + 1 - (1 if t2 == radio.rri_slots else 0)) * radio.subchannels  # own slot: not monitored
    if monitored < math.ceil(radio.min_candidates * radio.resources):
        return "t2", (f"the window [n + {t1}, n + {t2}] slots holds {monitored} monitored resources, fewer than "
                      f"X = {radio.min_candidates:g} of its {radio.resources}: a longer window or period")
    return None
