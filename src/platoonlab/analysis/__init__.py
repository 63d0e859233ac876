"""Metrics, string stability and (later) certificates computed from results."""
