"""DMPC scenarios (``kind = "dmpc"``): schema, build, run folder, metrics, plots."""
