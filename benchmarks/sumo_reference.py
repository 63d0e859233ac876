"""The same 8-vehicle platoon in SUMO, driven through libsumo: the speed reference.

A 10 km straight one-lane road built with SUMO's netconvert; vehicles of type
carFollowModel="CC" (SUMO's PLEXE model, default controller), the leader's speed set
every step from the trapezoid profile; optionally positions, speeds and accelerations of
every vehicle read back every few steps, or SUMO's FCD output written.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def build_network(folder: Path) -> Path:
    import sumo

    bin_dir = Path(sumo.SUMO_HOME) / "bin"
    (folder / "road.nod.xml").write_text(
        '<nodes><node id="a" x="0" y="0"/><node id="b" x="10000" y="0"/></nodes>\n')
    (folder / "road.edg.xml").write_text(
        '<edges><edge id="road" from="a" to="b" numLanes="1" speed="50"/></edges>\n')
    net = folder / "road.net.xml"
    subprocess.run([str(bin_dir / "netconvert"), "-n", str(folder / "road.nod.xml"), "-e",
                    str(folder / "road.edg.xml"), "-o", str(net), "--no-warnings"], check=True,
                   capture_output=True)
    return net


@dataclass(frozen=True)
class SumoTiming:
    stepping: float  # [s] the stepping loop alone
    whole: float  # [s] start-up, stepping and shutdown (files flushed); not netconvert


def run_sumo(n_vehicles: int, duration: float, dt: float, log_every: int, v_ref: np.ndarray,
             fcd: Path | None = None) -> SumoTiming:
    """Wall times of one SUMO run (network building excluded).

    log_every: read every vehicle's position, speed and acceleration back every that many
    steps (0: never, the simulation alone); fcd: SUMO writes its FCD output there."""
    import libsumo

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        net = build_network(folder)
        spacing = 9.0  # 4 m vehicle + 5 m gap
        vehicles = "".join(
            f'<vehicle id="v{i}" type="cc" route="r" depart="0" departPos="{1000 - i * spacing:.1f}" '
            f'departSpeed="20"/>' for i in range(n_vehicles))
        (folder / "platoon.rou.xml").write_text(
            '<routes><vType id="cc" carFollowModel="CC" lanesCount="1" accel="2.5" decel="9" length="4" minGap="0" '
            f'maxSpeed="50"/><route id="r" edges="road"/>{vehicles}</routes>\n')
        options = ["sumo", "-n", str(net), "-r", str(folder / "platoon.rou.xml"), "--step-length", str(dt),
                   "--no-step-log", "--no-warnings", "--duration-log.disable"]
        begin = time.perf_counter()
        libsumo.start(options + ([] if fcd is None else ["--fcd-output", str(fcd)]))
        try:
            ids = [f"v{i}" for i in range(n_vehicles)]
            log = []
            steps = int(round(duration / dt))
            start = time.perf_counter()
            for k in range(steps):
                libsumo.vehicle.setSpeed("v0", float(v_ref[k]))
                libsumo.simulationStep()
                if log_every and k % log_every == 0:
                    log.append([(libsumo.vehicle.getLanePosition(v), libsumo.vehicle.getSpeed(v),
                                 libsumo.vehicle.getAcceleration(v)) for v in ids])
            elapsed = time.perf_counter() - start
        finally:
            libsumo.close()
        whole = time.perf_counter() - begin
    assert len(log) == ((steps + log_every - 1) // log_every if log_every else 0)
    return SumoTiming(elapsed, whole)
