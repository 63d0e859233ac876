"""Parameters of beacons relayed by a 4G/5G base station (``network.channel = { type = "cellular-uu" }``).

Defaults are LTE FDD's (3GPP TS 36.213: uplink grant to PUSCH n + 4, synchronous HARQ with an 8 ms
round trip, 1 ms TTI), a 10 ms scheduling-request period, a 10 % first-transmission block error
target, 4 transmissions at most, a 10 ms core network and an M/M/1 queue at 50 % load with 1 ms
mean service at the gateway; docs/network.md lists each with its source. 5G NR: set ``tti`` to the
slot (1 ms / 2^mu), the grant and HARQ delays in slots, ``core_latency`` to an edge's.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CellularUu:
    level: str = "analytical"
    sr_period: float = 0.01  # scheduling-request opportunities every [s]
    grant_delay: float = 0.004  # scheduling request to uplink grant [s]
    k2: float = 0.004  # uplink grant to PUSCH [s] (TS 36.213 8.0: n + 4)
    tti: float = 0.001  # [s]
    harq_rtt: float = 0.008  # a retransmission's extra delay [s] (TS 36.213 8.0, FDD)
    bler: float = 0.1  # block error rate of each (re)transmission [-]
    max_transmissions: int = 4
    core_latency: float = 0.01  # base station -> core -> base station [s]
    service: float = 0.001  # mean service time of the core's queue [s]
    load: float = 0.5  # its utilization rho [-]
    dl_bler: float = 0.1
    trace: tuple[float, ...] = ()  # measured end-to-end latencies [s]: replace the law when given

    @property
    def kind(self) -> str:
        return "cellular-uu"
