"""IEEE 802.11p beacons (docs/network.md): path loss, fading, PHY timing and error model,
the analytical per-link level and the frame-level medium.

- :mod:`.params`     the radio's parameters (one frozen dataclass, built from the scenario)
- :mod:`.pathloss`   mean received power: free space with exponent alpha, two-ray interference
- :mod:`.fading`     Nakagami-m with m per distance band, its closed-form success probability
- :mod:`.phy`        OFDM 10 MHz airtime, the NIST chunk error model at 6 Mbit/s
- :mod:`.analytical` PDR(d) as a table both engines interpolate alike, latencies
- :mod:`.frame`      the shared medium: CSMA/CA broadcast, SINR with every overlapping frame
- :mod:`.stats`      per-link delivery counts, distances and latencies, and network.links
"""
