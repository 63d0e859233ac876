"""SUMO bridge (the ``[sumo]`` extra: eclipse-sumo + libsumo)."""
