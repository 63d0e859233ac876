"""4G/5G beacons through the base station (Uu), analytical level (docs/network.md, "Cellular Uu").

- :mod:`.params`  the link's parameters (one frozen dataclass, built from the scenario)
- :mod:`.latency` the end-to-end latency law (uplink grant, HARQ, core, queueing, downlink) as a
                  quantile table, or a measured trace's; the delivery probability
"""
