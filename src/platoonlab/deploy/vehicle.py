"""One vehicle's process: at every control step, receive, compute the information ages,
step the controller, step the plant, send its beacon (docs/deploy.md).

The controller is the scenario's own object, the one the numpy engine steps
(core/engine.py), with a run axis of 1 and the platoon's state *as this vehicle knows it*:
its own row is its plant's state, each neighbour's the freshest beacon received from it,
and the link view (F, 1, E) holds, for each link into this vehicle, the sender's beacon
state and this vehicle's own state at the beacon's generation step (from its own history),
exactly as the engine's beacon view. Only this vehicle's row of the command is used; links
into other vehicles keep the initial formation (every vehicle knows it at t = 0, as in
the engine) and feed rows that are thrown away.

Clock assumption: generation timestamps are CLOCK_REALTIME and clocks are synchronized
(one host: the same clock; several hosts: PTP or NTP). The information age of link
i <- j at step k is ``t - t_gen`` with t the instant this vehicle reads its inbox at that
step, on its realtime clock (so a late tick sees older information, as it is). A clock offset shows as a shift of every age and of the measured latency of
the link; the smallest measured one-way delay of each link, which a receiver logs, is an
estimate of the sender's offset (plus the least latency). A vehicle running behind
(catching up late steps) holds a beacon generated at a step it has not reached until it
reaches it: its plant's time is its step count, and a beacon from its future would be a
look-ahead the engine never has (and its own state at that step does not exist yet).

Scheduling: ``rt_priority`` > 0 asks for SCHED_FIFO at that priority (root or
CAP_SYS_NICE); refused, the process runs under the normal scheduler and logs which ran.

Radar: the software-in-the-loop plant has no radar. A law that reads one (PLEXE family)
gets the gap and relative speed computed from its predecessor's freshest beacon: a radar
as old as that beacon (the engine's radar is undelayed; the twin check shows the
difference).

Run: ``python -m platoonlab.deploy.vehicle CONFIG.json``; it prints ``ready`` once built,
reads ``start <realtime ns>`` from stdin, and logs into the config's folder as it runs
(steps.bin, packets.bin: flushed every few steps, so a killed process leaves its log up
to its last flush).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ..control.sensors import Sensors
from ..core.history import POS, SPD
from ..network.view import LinkView
from . import wire
from .clock import Scheduler
from .plant_sim import SimPlant
from .process import StepLog, release_offset_ns, step_dtype, vehicle_main
from .transport import READ_LIMIT, BeaconSocket, Inbox, link_emulator

def build(config: dict):
    from ..scenario.build import build_model
    from ..scenario.load import load

    loaded = load(config["scenario"], config.get("overrides", []))
    return loaded, build_model(loaded)


class VehicleProcess:
    def __init__(self, config: dict):
        self.config = config
        self.i = i = int(config["vehicle"])
        self.loaded, self.model = build(config)
        m = self.model
        self.dt, self.K = m.grid.dt, m.grid.n_steps
        self.links = m.links
        self.n = m.vehicles.n
        self.in_links = np.flatnonzero(m.links.receiver == i)
        self.in_senders = m.links.sender[self.in_links]
        self.listeners = sorted({int(r) for r, s in zip(m.links.receiver, m.links.sender) if s == i})
        self.addresses = [tuple(a) for a in config["addresses"]]
        broadcast = config.get("broadcast")
        self.peers = [tuple(broadcast)] if broadcast else [self.addresses[r] for r in self.listeners]
        if config.get("tap") and not broadcast:  # an attacker eavesdropping on the medium (attacker.py)
            self.peers.append(tuple(config["tap"]))
        # --auth: beacons signed and checked with the run's key (wire.py); None: unsigned
        self.key = bytes.fromhex(config["key"]) if config.get("key") else None
        if config.get("signing"):  # --sign: its own private key, every sender's public key (keys.py)
            from .keys import SenderKeys

            self.key = SenderKeys(config["signing"]["private"], config["signing"]["public"])
        if config.get("plant", "sim") == "sim":
            self.plant = SimPlant(m, i)
        elif config["plant"] == "sumo":  # one TraCI client of the run's SUMO server (plant_sumo.py)
            from .plant_sumo import SumoVehiclePlant

            self.plant = SumoVehiclePlant(m, i, int(config["sumo_port"]), int(config["sumo_clients"]))
        else:  # a ROS 2 robot (a TurtleBot3, real or simulated) on the DDS domain
            from .plant_ros2 import RosPlant

            self.plant = RosPlant(m, i, f"tb3_{i}", int(config.get("ros2_domain", 0)))
            if not self.plant.wait_for_odometry():
                raise RuntimeError(f"no odometry on /tb3_{i}/odom (ROS 2 domain {config.get('ros2_domain', 0)})")
        self.sense = getattr(self.plant, "sense", None)
        self.controller = m.controller
        self.ctrl_state = self.controller.init(1)
        self.records = tuple(getattr(self.controller, "link_records", ()))
        # The DMPC exchanges predicted trajectories (wire version 2): each follower sends its
        # own with every beacon and steps the controller with the ones it received; its own
        # row of the DMPC's records (modes, counters) is logged for the run's metrics.
        self.dmpc = hasattr(self.controller, "beacon_trajectory")
        self.vehicle_records = tuple(self.controller.vehicle_records) if self.dmpc and i > 0 else ()
        self.horizon = self.controller.p.horizon if self.dmpc else None
        self.trajectories: dict[int, tuple] = {}  # sender -> (generation step, made, (3, N+1)) received
        if self.dmpc:
            self.controller.solve_only = i
        # The platoon as this vehicle knows it: its row its own state, the others' their freshest beacon.
        initial = np.zeros((self.n, 4))
        initial[:, :3] = m.initial.T
        self.known = initial.copy()
        self.fresh = np.zeros(self.n, dtype=np.int64)  # generation step of each vehicle's freshest beacon
        self.own_history = np.empty((self.K + 1, 4))
        fields = np.moveaxis(initial[None], -1, 0)  # (F, 1, N)
        self.view = LinkView(sender=fields[:, :, m.links.sender].copy(), own=fields[:, :, m.links.receiver].copy(),
                             age=np.zeros((1, m.links.size)))
        self.sensors = Sensors(own=initial[None].copy(), gap=np.full((1, self.n), np.inf), rel_speed=np.zeros((1, self.n)))
        self.needs_radar = getattr(self.controller, "needs_radar", False)
        if self.dmpc and i > 0:
            self._warm_up()
        else:
            self._warm_up_kernels()
        self.leader_u = m.leader_accel + m.leader_gain * m.leader_speed
        beacons = m.network
        self.period, self.phase = beacons.period_steps, int(beacons.phase_steps[i]) % beacons.period_steps
        faults = config.get("faults", {})
        self.clock_offset_ns = int(round(float(faults.get("clock_offset", 0.0)) * 1e9))
        self.duplicate = bool(faults.get("duplicate", False))
        self.reorder = bool(faults.get("reorder", False))
        self._held: bytes | None = None
        multicast = config.get("multicast_interface")  # broadcast holds the group then
        self.socket = BeaconSocket(("", broadcast[1]) if broadcast else self.addresses[i],
                                   broadcast=bool(broadcast) and not multicast,
                                   multicast=(broadcast[0], multicast) if multicast else None)
        ch = beacons.channel
        late = {int(k): float(v) for k, v in config.get("late", {}).items()}  # sender -> extra delay [s]
        seed = int(config.get("seed", 0))
        self.emulators = {int(j): link_emulator(ch, int(e), seed, f"deploy/emulation/link{int(e)}", late.get(int(j), 0.0))
                          for e, j in zip(self.in_links, self.in_senders)}
        self.stop = False
        self.read_limit_hits = 0  # steps that read READ_LIMIT datagrams (a flood)
        self.log_dir = Path(config["log_dir"])
        self.dtype = step_dtype(self.in_links.size, len(self.records), len(self.vehicle_records))
        (self.log_dir / f"vehicle{i}.json").write_text(json.dumps({
            "vehicle": i, "in_links": self.in_links.tolist(), "records": list(self.records),
            "vehicle_records": list(self.vehicle_records),
            "step_dtype": self.dtype.descr, "timestamps": self.socket.timestamps}, default=str))
        self.log = StepLog(self.log_dir, i, self.dtype)
        self.early: list = []

    # ------------------------------------------------------------------ one step
    def receive(self, k: int, now_ns: int) -> None:
        # At most READ_LIMIT datagrams a step: a flood (a DoS) then fills the socket's buffer
        # and the kernel drops what does not fit, beacons included, instead of the loop
        # spending its period reading it (its deadline missed step after step).
        datagrams = self.socket.receive_all(now_ns, READ_LIMIT)
        self.read_limit_hits += len(datagrams) == READ_LIMIT
        for datagram, t_rx in datagrams:
            got = self.inbox.accept(datagram, t_rx, self.key)
            if got is not None:
                b, t_rx, dropped = got
                self.log.packets.append((b.sender, b.sequence, b.t_gen_ns, t_rx, dropped, k))
        due = self.inbox.due(now_ns)
        if self.early:  # beacons from steps this vehicle had not reached when they came (it was behind)
            due, self.early = self.early + due, []
        for b in due:
            if b.sequence > k:  # from this vehicle's future: held until its plant reaches that step
                self.early.append(b)
                continue
            j = b.sender
            if b.sequence >= self.fresh[j]:  # the freshest: a late, duplicated or reordered older one changes nothing
                self.fresh[j] = b.sequence
                self.known[j] = b.state
                self.t_gen[j] = b.t_gen_ns
                if b.trajectory is not None:
                    self.trajectories[j] = (b.sequence, b.made, np.reshape(b.trajectory, (3, -1)))

    def control(self, k: int, t_k_ns: int) -> float:
        """This vehicle's command at step k (before saturation)."""
        i, own = self.i, self.plant.state[0, 0]
        self.own_history[k] = own
        if i == 0:
            return float(self.leader_u[k] - self.model.leader_gain * own[SPD])
        view = self.view
        for e, j in zip(self.in_links, self.in_senders):
            view.sender[:, 0, e] = self.known[j]
            view.own[:, 0, e] = self.own_history[self.fresh[j]]
            view.age[0, e] = (t_k_ns - self.t_gen[j]) * 1e-9
        platoon = self.sensors.own[0]
        platoon[:] = self.known
        platoon[i] = own
        self.sensors.time = k * self.dt
        if self.dmpc:
            self._dmpc_information(k)
        if self.needs_radar and i > 0:
            ahead = platoon[i - 1]
            self.sensors.gap[0, i] = ahead[POS] - self.model.vehicles.length[i - 1] - own[POS]
            self.sensors.rel_speed[0, i] = ahead[SPD] - own[SPD]
        u, self.ctrl_state = self.controller.step(view, self.sensors, self.ctrl_state)
        return float(u[0, i])

    def _warm_up(self) -> None:
        """Two throw-away control instants before ``ready``: the solvers' and the compiled
        kernels' first calls (the second instant's shift of a trajectory, eq. 23, is another
        kernel) took 1.7-2.9 s, 35-60 periods missed at the start."""
        view = LinkView(sender=self.view.sender.copy(), own=self.view.own.copy(), age=self.view.age.copy())
        sensors = Sensors(own=self.sensors.own.copy(), gap=self.sensors.gap.copy(),
                          rel_speed=self.sensors.rel_speed.copy())
        state = self.controller.init(1)
        for k in range(2 * self.controller.p.every + 1):
            view.gen_step = np.full((1, self.links.size), k, dtype=np.int64)
            _, state = self.controller.step(view, sensors, state)
        self.controller.solve_times.clear()
        self.controller.outcomes.clear()

    def _warm_up_kernels(self) -> None:
        """One throw-away step of the law and of the plant's integrator before ``ready``: both
        run compiled kernels (control/*_kernels.py, vehicles/plant_kernels.py), loaded from
        the disk cache or compiled at their first call; at the first real step that took
        seconds, every period of it missed and the platoon's beacons with it."""
        view = LinkView(sender=self.view.sender.copy(), own=self.view.own.copy(), age=self.view.age.copy())
        sensors = Sensors(own=self.sensors.own.copy(), gap=self.sensors.gap.copy(),
                          rel_speed=self.sensors.rel_speed.copy())
        self.controller.step(view, sensors, self.controller.init(1))
        for role in ("integrator", "saturation", "reference"):  # SimPlant's, RosPlant's, SumoVehiclePlant's
            integrator = getattr(self.plant, role, None)
            if integrator is not None:
                state = self.plant.state.copy()
                u = integrator.command(state, np.zeros((1, 1)))
                integrator.advance(state, u.copy(), u, None)

    def _dmpc_information(self, k: int) -> None:
        """The DMPC's view of the network: exact generation steps (the waiting mechanism and
        the leader's plan count in steps, not in measured seconds) and, on each link from a
        follower, the trajectory that came with its freshest beacon. Links into the other
        vehicles look fresh (generation step k): their rows are thrown away, and the rounds
        wait for this vehicle's own links only (docs/deploy.md, "The DMPC")."""
        gen = np.full((1, self.links.size), k, dtype=np.int64)
        gen[0, self.in_links] = self.fresh[self.in_senders]
        self.view.gen_step = gen
        for e, j in zip(self.in_links, self.in_senders):
            got = self.trajectories.get(int(j))
            if got is not None and got[0] != self.ctrl_state.held_gen[0, e]:
                self.ctrl_state = self.controller.with_received(self.ctrl_state, int(e), *got)

    def send(self, k: int, u_cmd: float) -> None:
        if (k - self.phase) % self.period:
            return
        own = self.plant.state[0, 0]
        extra = {}
        if self.dmpc and self.i > 0:  # x*_i as of the newest instant before k, as the engine's beacon of step k
            made, traj = self.controller.beacon_trajectory(self.ctrl_state, self.i, k)
            extra = {"made": made, "trajectory": tuple(map(float, np.ravel(traj)))}
        beacon = wire.Beacon(self.i, k, time.time_ns() + self.clock_offset_ns, tuple(map(float, own)), u_cmd, **extra)
        data = wire.encode(beacon, self.key)
        if self.reorder:  # swap each pair of beacons: the older arrives after the newer
            if self._held is None:
                self._held = data
                return
            data, held = self._held, data
            self.socket.send(held, self.peers)
            self._held = None
        self.socket.send(data, self.peers)
        if self.duplicate:
            self.socket.send(data, self.peers)

    def _vehicle_row(self, row) -> None:
        if self.vehicle_records:
            row["vrec"] = np.asarray(self.controller.vehicle_values(self.ctrl_state))[:, 0, self.i]

    def run(self, start_realtime_ns: int) -> None:
        i, dt = self.i, self.dt
        mono_minus_real = time.monotonic_ns() - time.time_ns()
        sched = Scheduler(start_realtime_ns + mono_minus_real + release_offset_ns(self.config, dt), dt)
        self.inbox = Inbox(self.emulators, start_realtime_ns, horizon=self.horizon,
                           trajectory_from={int(j) for j in self.in_senders if j != 0} if self.dmpc else set())
        self.t_gen = np.full(self.n, start_realtime_ns, dtype=np.int64)  # the initial formation: known at t = 0
        held_u = 0.0
        k = -1
        while not self.stop and k < self.K:
            tick = sched.next()
            for s in range(k + 1, min(tick.step, self.K + 1)):  # skipped: the plant moves on under the held command
                self.own_history[s] = self.plant.state[0, 0]
                row = self.log.row()
                row["step"], row["release"], row["skipped"], row["missed"] = s, sched.release_of(s), 1, 1
                row["lateness"], row["busy"] = np.nan, np.nan
                row["state"] = self.plant.state[0, 0, :3].tolist() + [held_u]
                if self.in_links.size:
                    row["gen"], row["age"] = self.fresh[self.in_senders], np.nan
                if self.dmpc and i > 0:  # its rounds and log of trajectories go on, the command is not applied
                    self.control(s, time.time_ns() + self.clock_offset_ns)
                    self._vehicle_row(row)
                if s < self.K:
                    self.plant.advance(s, held_u, held_u)
            k = tick.step
            if k > self.K:
                break
            if self.sense is not None:  # a robot: its newest odometry
                self.sense()
            now = time.time_ns()
            self.receive(k, now)
            u = self.control(k, now + self.clock_offset_ns)
            u_cmd = self.plant.command(u)
            self.send(k, u_cmd)
            row = self.log.row()
            row["step"], row["release"], row["skipped"] = k, tick.release_ns, 0
            row["state"] = self.plant.state[0, 0, :3].tolist() + [u_cmd]
            if self.in_links.size:
                row["gen"] = self.fresh[self.in_senders]
                row["age"] = self.view.age[0, self.in_links]
                if self.records:
                    row["records"] = np.asarray(self.controller.link_values(self.ctrl_state))[:, 0, self.in_links]
            if i > 0:
                self._vehicle_row(row)
            if k < self.K:
                self.plant.advance(k, u, u_cmd)
            held_u = u_cmd
            self.log.end_step(row, k, tick, sched)
        self.log.close()
        self.socket.close()
        if hasattr(self.plant, "close"):
            self.plant.close()
        (self.log_dir / f"vehicle{i}.end.json").write_text(json.dumps({  # a killed process writes none
            "rejected_datagrams": self.inbox.rejected, "ignored_beacons": self.inbox.ignored,
            "send_errors": self.socket.send_errors, "read_limit_hits": self.read_limit_hits,
            "odometry_messages": getattr(self.plant, "odometry_messages", None),
            **({"solve_times": self.controller.solve_times,
                "solver_outcomes": [[s, st, c] for (s, st), c in self.controller.outcomes.items()]}
               if self.dmpc else {})}))


def main(argv: list[str]) -> int:
    return vehicle_main(VehicleProcess, argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
