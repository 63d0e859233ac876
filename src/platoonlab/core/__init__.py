"""State arrays, time grid, the tick loop, integrators, random streams and errors."""
