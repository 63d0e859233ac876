"""Join in the middle: this project's duration beside PLEXE's, for the same speeds and gaps.

    .venv/bin/python benchmarks/join_middle_plexe.py

PLEXE's join in the middle is the script plexe-pyapi examples/joindemo.py (read, not
copied; docs/manoeuvres.md): it publishes no duration, so its figure here is obtained by
running its flow, step for step, in SUMO's CC car-following model through libsumo:

- its set-up (joindemo.py ``add_vehicles``, utils.py ``add_platooning_vehicle``,
  cfg/freeway.rou.xml's ``vtypeauto``): 8 CC vehicles, 4 m long, 5 m apart at 120 km/h in
  lane 0, the leader on ACC (1.5 s), the others on CACC with xi = 2, omega_n = 1 rad/s,
  C1 = 0.5; the joiner in lane 1, 103 m behind vehicle 2's front, on ACC; tau 0.5 s,
  accel 2.5, decel 8 m/s^2, ccAccel 1.5 m/s^2; step 0.01 s; ``--lanechange.duration 3``;
- every 0.1 s each follower gets its leader's and predecessor's data, and the GPS
  distance to its predecessor for the faked CACC (utils.py ``communicate``);
- at 1 s the joiner switches to the faked CACC behind vehicle 2 at JOIN_DISTANCE = 10 m,
  cruise speed + 15 m/s; when its distance to vehicle 2 is below 11 m, vehicle 3 follows
  the joiner on the faked CACC at 10 m and leads vehicles 4-7; when vehicle 3's distance to
  vehicle 2 exceeds 22 m the joiner is sent into lane 0 without a check and everyone
  returns to CACC at 5 m.

This project's side: the ``join-middle`` built-in with joindemo's CACC gains (xi = 2,
omega_n = 1) and a 3 s lane change, ideal channel, one run; and the built-in as it is
(SUMO CC's default gains, omega_n = 0.2, and 4 s). Phases are timed from the manoeuvre's
start at 1 s: in position, gap open, the joiner centred in lane 0.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

SPEED = 120.0 / 3.6
LENGTH, DISTANCE, JOIN_DISTANCE = 4.0, 5.0, 10.0
N = 8
DT = 0.01
OFFSET = 200.0  # [m] joindemo's positions are this far down the SUMO road


def _text(x) -> str:
    return repr(float(x))


def plexe_joindemo(duration: float = 80.0) -> dict:
    """joindemo's flow in SUMO's CC model; the instants [s] of its phases."""
    import libsumo as ls

    from platoonlab.adapters.sumo.tools import straight_road

    ids = [f"v.{i}" for i in range(N + 1)]
    joiner, front, behind = ids[N], ids[2], ids[3]
    with tempfile.TemporaryDirectory(prefix="platoonlab-joindemo-") as tmp:
        folder = Path(tmp)
        net = straight_road(folder, length=20000.0, speed=60.0, lanes=2)
        vtype = ('<vType id="auto" accel="2.5" decel="8" length="4" minGap="0" maxSpeed="1000" carFollowModel="CC" '
                 'tauEngine="0.5" omegaN="0.2" xi="1" c1="0.5" lanesCount="2" ccAccel="1.5" speedFactor="1" '
                 'speedDev="0"/>')
        # joindemo: member i at (n - i + 1) (DISTANCE + LENGTH) + 50 in lane 0, the joiner at 10 in lane 1.
        vehicles = [(ids[i], (N - i + 1) * (DISTANCE + LENGTH) + 50.0, 0) for i in range(N)] + [(joiner, 10.0, 1)]
        rows = "\n".join(f'  <vehicle id="{v}" type="auto" route="r" depart="0" departPos="{_text(x + OFFSET)}" '
                         f'departLane="{lane}" departSpeed="{_text(SPEED)}"/>' for v, x, lane in vehicles)
        routes = folder / "join.rou.xml"
        routes.write_text(f'<routes>\n  {vtype}\n  <route id="r" edges="road"/>\n{rows}\n</routes>\n')
        ls.start(["sumo", "-n", str(net), "-r", str(routes), "--step-length", _text(DT), "--lanechange.duration", "3",
                  "--no-step-log", "--no-warnings", "--duration-log.disable", "--collision.action", "none"])
        try:
            return _drive(ls, ids, joiner, front, behind, duration)
        finally:
            ls.close()


def _drive(ls, ids, joiner, front, behind, duration) -> dict:
    par = ls.vehicle.setParameter

    def data(v):
        # CC's "ccsa": speed, acceleration, controller acceleration u, x, y, time.
        speed, acc, u, x, y, t = (float(f) for f in ls.vehicle.getParameter(v, "carFollowModel.ccsa").split(":")[:6])
        return speed, acc, u, x, y, t

    def gps_distance(a, b):  # utils.py get_distance: centre to centre minus one length
        (xa, ya), (xb, yb) = ls.vehicle.getPosition(a), ls.vehicle.getPosition(b)
        return float(np.hypot(xa - xb, ya - yb)) - LENGTH

    ls.simulationStep()  # insertion
    for i, v in enumerate(ids):
        for key, value in (("ccsp", DISTANCE), ("ccxi", 2.0), ("ccon", 1.0), ("ccc1", 0.5), ("ccds", SPEED),
                           ("ccaht", 1.5)):
            par(v, f"carFollowModel.{key}", _text(value))
        ls.vehicle.setLaneChangeMode(v, 0)  # set_fixed_lane(..., safe=False): no lane change of its own
        ls.vehicle.setSpeedMode(v, 0)
        par(v, "carFollowModel.ccac", "1" if i in (0, N) else "2")
    par(joiner, "carFollowModel.ccsp", _text(JOIN_DISTANCE))
    topology = {ids[i]: {"front": ids[i - 1], "leader": ids[0]} for i in range(1, N)}
    state, out = "approach", {}
    steps = int(round(duration / DT))
    y_lane0 = None
    for step in range(1, steps + 1):
        ls.simulationStep()
        if y_lane0 is None:
            y_lane0 = ls.vehicle.getPosition(ids[0])[1]
        t = step * DT
        if step % 10 == 1:  # utils.py communicate, every 100 ms
            for v, link in topology.items():
                ld, fd = data(link["leader"]), data(link["front"])
                par(v, "carFollowModel.cclsa", ":".join(_text(f) for f in (ld[0], ld[1], ld[3], ld[4], ld[5], ld[2])))
                par(v, "carFollowModel.cclfd", ":".join(_text(f) for f in (ld[0], ld[1], ld[2])))
                par(v, "carFollowModel.ccpsa", ":".join(_text(f) for f in (fd[0], fd[1], fd[3], fd[4], fd[5], fd[2])))
                par(v, "carFollowModel.ccffd", ":".join(_text(f) for f in (fd[0], fd[1], gps_distance(v, link["front"]),
                                                                             fd[2])))
        if step == 100:  # get_in_position: faked CACC behind vehicle 2, cruise + 15 m/s
            topology[joiner] = {"leader": ids[0], "front": front}
            par(joiner, "carFollowModel.ccds", _text(SPEED + 15.0))
            par(joiner, "carFollowModel.ccac", "3")
        if state == "approach" and step >= 100 and gps_distance(joiner, front) < JOIN_DISTANCE + 1.0:
            state, out["in_position"] = "opening", t
            for i in range(4, N):  # open_gap: a temporary platoon led by vehicle 3
                topology[ids[i]]["leader"] = behind
            topology[behind]["front"] = joiner
            par(behind, "carFollowModel.ccac", "3")
            par(behind, "carFollowModel.ccsp", _text(JOIN_DISTANCE))
        if state == "opening" and gps_distance(behind, front) > 2.0 * JOIN_DISTANCE + 2.0:
            state, out["gap_open"] = "entering", t
            for v in (joiner, behind):
                par(v, "carFollowModel.ccac", "2")
                par(v, "carFollowModel.ccsp", _text(DISTANCE))
            for i in range(4, N):
                topology[ids[i]]["leader"] = ids[0]
        if state == "entering":
            if ls.vehicle.getLaneIndex(joiner) != 0:
                ls.vehicle.changeLane(joiner, 0, 0.0)  # set_fixed_lane(joiner, 0, safe=False), re-asked every step
            if abs(ls.vehicle.getPosition(joiner)[1] - y_lane0) < 0.01:
                state, out["in_lane"] = "done", t
    out["start"] = 1.0
    return out


def ours(overrides: list[str]) -> dict:
    from platoonlab.core.rng import run_keys
    from platoonlab.manoeuvres import builtin, simulate
    from platoonlab.manoeuvres.protocol import J_IN_POSITION, J_MERGING

    setup = builtin("join-middle", overrides)
    result = simulate(setup, run_keys(0, 1))
    phase, t = result.phase[:, 0, 8], result.time
    y = result.y[:, 0, 8]
    merging = np.flatnonzero(phase == J_MERGING)
    return {"start": setup.manoeuvres[0].at, "in_position": float(t[np.argmax(phase == J_IN_POSITION)]),
            "gap_open": float(t[merging[0]]) if merging.size else None,
            "in_lane": float(t[np.argmax((y == 0.0) & (np.arange(t.size) > (merging[0] if merging.size else 0)))]),
            "done": float(result.done[0, 0] * setup.dt) if result.done[0, 0] >= 0 else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "join_middle_plexe.json")
    args = parser.parse_args()
    rows = {"PLEXE joindemo in SUMO CC (xi 2, omega_n 1, 3 s lane change)": plexe_joindemo(),
            "platoonlab join-middle, joindemo's gains, 3 s lane change":
                ours(["controller.xi=2.0", "controller.omega_n=1.0", "road.change_duration=3.0"]),
            "platoonlab join-middle as built (xi 1, omega_n 0.2, 4 s)": ours([])}
    print("| run | in position [s] | gap open [s] | joiner in lane 0 [s] | protocol's DONE [s] |")
    print("|---|---:|---:|---:|---:|")
    for name, r in rows.items():
        def since(key):
            return "-" if r.get(key) is None else f"{r[key] - r['start']:.2f}"
        print(f"| {name} | {since('in_position')} | {since('gap_open')} | {since('in_lane')} | {since('done')} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
