"""The lane-by-lane bird's-eye PNG of a manoeuvre run."""

import dataclasses

from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtins, simulate
from platoonlab.report.manoeuvres import birdseye_lanes


def test_the_birdseye_view_writes_a_png(tmp_path):
    setup = builtins.split()
    steps = 1000
    setup = dataclasses.replace(setup, duration=10.0, leader_speed=setup.leader_speed[:steps + 1],
                                leader_accel=setup.leader_accel[:steps + 1])
    path = birdseye_lanes(simulate(setup, run_keys(0, 1)), tmp_path / "split.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert not list(tmp_path.glob("*.tmp"))  # written atomically
