"""C-V2X sidelink beacons, LTE-V2X Mode 4 (docs/network.md, "C-V2X sidelink").

- :mod:`.params`      the sidelink's parameters (one frozen dataclass, built from the scenario)
- :mod:`.propagation` path loss in dB (WINNER+ B1, 3GPP TR 37.885 highway, free space) and log-normal shadowing
- :mod:`.bler`        block error rate against SINR of the paper's two MCS (190-byte packets)
- :mod:`.analytical`  the analytical model of Gonzalez-Martin et al. (IEEE TVT 2019): PDR(d) and its four
                      error types, the channel busy ratio, the tables the engines read
- :mod:`.kernel`      the event level's subframe and SB-SPS resource selection (3GPP TS 36.213 14.1.1.6), compiled
- :mod:`.event`       the event level: subframe by subframe, every transmission's SINR, each packet's error type
"""
