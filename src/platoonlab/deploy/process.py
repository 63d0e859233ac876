"""What every deployed process shares: the launcher's handshake, the scheduler it asks for,
and a vehicle's step and packet logs (docs/deploy.md).

The handshake: a process is built from its CONFIG.json, prints ``ready``, reads ``start
<realtime ns>`` from stdin and runs until its last step or SIGTERM / SIGINT (which set its
``stop``). Its logs are flushed every few steps, so a killed process leaves them up to its
last flush (deploy/logs.py reads them).
"""

from __future__ import annotations

import gc
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

FLUSH_EVERY = 25  # steps between two flushes of the logs
PACKET_DTYPE = np.dtype([("sender", "<i4"), ("sequence", "<i8"), ("t_gen", "<i8"), ("t_rx", "<i8"),
                         ("dropped", "u1"), ("step", "<i8")])


def step_dtype(n_in: int, n_records: int, n_vehicle_records: int = 0) -> np.dtype:
    """One row per control step of a vehicle with n_in incoming links (and its own row of
    the controller's vehicle records, the DMPC's modes and counters)."""
    fields = [("step", "<i8"), ("release", "<i8"), ("lateness", "<f8"), ("busy", "<f8"), ("missed", "u1"),
              ("skipped", "u1"), ("state", "<f8", (4,))]
    if n_vehicle_records:
        fields += [("vrec", "<f8", (n_vehicle_records,))]
    if n_in:
        fields += [("gen", "<i8", (n_in,)), ("age", "<f8", (n_in,))]
        if n_records:
            fields += [("records", "<f8", (n_records, n_in))]
    return np.dtype(fields)


class StepLog:
    """``vehicle<i>.steps.bin`` (one ``dtype`` row per step) and ``vehicle<i>.packets.bin``
    (one PACKET_DTYPE row per datagram received), buffered and flushed together."""

    def __init__(self, log_dir: Path, vehicle: int, dtype: np.dtype):
        self.steps_file = open(log_dir / f"vehicle{vehicle}.steps.bin", "wb")
        self.packets_file = open(log_dir / f"vehicle{vehicle}.packets.bin", "wb")
        self.rows = np.zeros(4 * FLUSH_EVERY, dtype=dtype)
        self.n_rows = 0
        self.packets: list = []  # (sender, sequence, t_gen, t_rx, dropped, step)

    def row(self):
        """The next step's row, to fill in place."""
        if self.n_rows == self.rows.size:
            self.flush()
        row = self.rows[self.n_rows]
        self.n_rows += 1
        return row

    def end_step(self, row, k: int, tick, schedule) -> None:
        """Step k's timing into its row (how late it woke, how long it ran, whether it
        ended after the next release), now that its work is done; the logs flushed every
        FLUSH_EVERY steps."""
        end = time.monotonic_ns()
        row["lateness"], row["busy"] = (tick.woke_ns - tick.release_ns) * 1e-9, (end - tick.woke_ns) * 1e-9
        row["missed"] = schedule.missed(tick, end)
        if k % FLUSH_EVERY == 0:
            self.flush()

    def flush(self) -> None:
        self.rows[:self.n_rows].tofile(self.steps_file)
        self.n_rows = 0
        self.steps_file.flush()
        if self.packets:
            np.array(self.packets, dtype=PACKET_DTYPE).tofile(self.packets_file)
            self.packets.clear()
        self.packets_file.flush()

    def close(self) -> None:
        self.flush()
        self.steps_file.close()
        self.packets_file.close()


def release_offset_ns(config: dict, dt: float) -> int:
    """Where in the period this process's control steps are released [ns]: the launcher
    staggers its vehicles over the period (launcher.Fleet, ``release_offset``, a fraction of dt)."""
    return int(round(float(config.get("release_offset", 0.0)) * dt * 1e9))


def scheduler_policy(config: dict) -> str:
    """SCHED_FIFO at config's ``rt_priority`` when asked and allowed (root or CAP_SYS_NICE),
    else the normal scheduler: the policy that runs, as logged."""
    priority = int(config.get("rt_priority", 0))
    if priority <= 0:
        return "SCHED_OTHER"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO {priority}"
    except (OSError, AttributeError) as exc:
        return f"SCHED_OTHER (SCHED_FIFO refused: {exc})"


def log_scheduler(log_dir: Path, vehicle: int, config: dict) -> None:
    """The scheduler that runs, added to the vehicle's ``vehicle<i>.json``."""
    meta = log_dir / f"vehicle{vehicle}.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "scheduler": scheduler_policy(config)}))


def serve(process, freeze: bool = False) -> int:
    """The handshake, then ``process.run(start_realtime_ns)``. freeze: everything built so far
    (the scenario, scipy, numpy ...) out of the collector's reach, for a process with a
    deadline: a full collection of it took ~100 ms, every vehicle missing ~10 deadlines in a row."""
    def stop(signum, frame):
        process.stop = True
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    if freeze:
        gc.collect()
        gc.freeze()
    print("ready", flush=True)
    line = sys.stdin.readline().split()
    if len(line) != 2 or line[0] != "start":
        return 1
    process.run(int(line[1]))
    return 0


def vehicle_main(process_class, argv: list[str]) -> int:
    """A vehicle's program: ``process_class(config)`` built from argv[1], its scheduler
    logged, then the handshake and the run, with the collector frozen (a deadline)."""
    config = json.loads(Path(argv[1]).read_text())
    process = process_class(config)
    log_scheduler(process.log_dir, process.i, config)
    return serve(process, freeze=True)
