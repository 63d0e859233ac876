"""Topologies, beaconing, latency and loss models, and the receiver's view."""
