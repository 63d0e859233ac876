"""Faults in a deployed run: a follower killed, one frozen, late, duplicated and reordered
beacons, a clock offset. The others keep running, and the folder says what happened."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from platoonlab.deploy.faults import parse_fault
from platoonlab.deploy.launcher import DeployOptions, deploy

OVERRIDES = ["platoon.followers=4", "leader.t_start=0.3", "leader.v_cruise=24.0", "leader.accel=2.0"]
N, K = 5, 300
FAULTS = ["kill:2@1.0", "freeze:4@0.6+0.4", "late:0+0.02", "duplicate:3", "reorder:1", "clock:3+0.05"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "run"
    faults = [parse_fault(f, N) for f in FAULTS]
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=3.0, faults=faults), overrides=OVERRIDES, report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    return out, metrics


def _series(folder: Path, name: str) -> np.ndarray:
    ts = pq.read_table(folder / "timeseries.parquet")
    return ts[name].to_numpy(zero_copy_only=False).reshape(K + 1, N)


def test_killed_follower_others_run_on_without_collision(run):
    folder, metrics = run
    rt = metrics["realtime"]
    assert rt["exit_codes"]["2"] == -signal.SIGKILL
    assert any(a["fault"] == "kill:2@1" and a["at"] >= 1.0 for a in rt["applied"])
    position = _series(folder, "position")
    last = rt["vehicles"]["2"]["last_step"]
    assert 50 < last <= 110  # killed at 1 s; its log ends at its last flush before that
    assert np.isfinite(position[:last + 1, 2]).all() and np.isnan(position[last + 1:, 2]).all()
    others = [0, 1, 3, 4]
    assert np.isfinite(position[:, others]).all()
    assert rt["running"]["collisions"] == 0 and rt["running"]["min_gap"] > 0
    assert all(rt["vehicles"][str(v)]["last_step"] == K for v in others)
    # Vehicle 3 keeps the dead vehicle's last beacon: that link's information age grows
    links = pq.read_table(folder / "links.parquet").to_pydict()
    mask = (np.array(links["receiver"]) == 3) & (np.array(links["sender"]) == 2)
    age = np.array(links["age"])[mask]
    assert age[-1] > 1.5 and (np.diff(age[-100:]) > 0).all()


def test_frozen_follower_skips_the_steps_it_slept_through(run):
    folder, metrics = run
    v = metrics["realtime"]["vehicles"]["4"]
    assert v["last_step"] == K and v["skipped_steps"] >= 20  # 0.4 s = 40 steps, minus up to 10 caught up
    assert v["deadline_misses"] >= v["skipped_steps"]
    position = _series(folder, "position")[:, 4]
    assert (np.diff(position) > 0).all()  # its plant moved through them, under the held command


def test_packet_faults_are_seen_by_the_receivers(run):
    folder, metrics = run
    links = metrics["realtime"]["links"]
    assert links["4<-3"]["received"] >= 1.9 * links["4<-3"]["unique"]  # duplicate:3
    assert links["4<-3"]["min_one_way_delay_ms"] < -40.0  # clock:3+0.05: its clock 50 ms ahead
    for receiver in (1, 2, 3, 4):  # late:0+0.02: the leader's beacons are at least 20 ms old when used
        age = metrics["realtime"]["links"][f"{receiver}<-0"]["age"]
        assert age["p50_ms"] >= 20.0
    # reorder:1: the older beacon of each pair arrives after the newer one, and is not used
    packets = np.fromfile(folder / "vehicles" / "vehicle2.packets.bin",
                          dtype=[("sender", "<i4"), ("sequence", "<i8"), ("t_gen", "<i8"), ("t_rx", "<i8"),
                                 ("dropped", "u1"), ("step", "<i8")])
    seq = packets["sequence"][packets["sender"] == 1]
    assert (np.diff(seq) < 0).sum() >= 10
    gen = pq.read_table(folder / "links.parquet").to_pydict()
    mask = (np.array(gen["receiver"]) == 2) & (np.array(gen["sender"]) == 1)
    used = np.array(gen["generation_step"])[mask]
    assert (np.diff(used[np.isfinite(used)]) >= 0).all()  # the freshest only: never back in time


def test_twin_compares_the_followers_whose_process_ran_throughout(run):
    _, metrics = run
    twin = metrics["twin"]
    # 2 died: the gaps 1->2 and 2->3 have no deployed value after its death
    assert twin["followers_compared"] == [1, 4]
    assert twin["rms_gap_difference"] is not None and twin["rms_gap_difference"] >= 0


def test_ctrl_c_stops_every_process_and_leaves_a_complete_folder(tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    proc = subprocess.Popen([sys.executable, "-m", "platoonlab", "deploy", "deploy-lpf-loopback", "--out", str(out),
                             "--duration", "30", "--no-report", "--set", "platoon.followers=2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    line = proc.stderr.readline()  # "NAME: 3 vehicle processes ..." once they are all started
    assert b"vehicle processes" in line, line
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    rt = metrics["realtime"]
    assert rt["interrupted"] and 0 < rt["completed_step"] < 3000
    ts = pq.read_table(out / "timeseries.parquet")
    assert ts.num_rows == 3 * 3001  # the scenario's grid; the steps not run are NaN
    assert (out / "manifest.json").is_file() and not list(tmp_path.glob(".run*"))
