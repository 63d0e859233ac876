"""Each vehicle process in its own network namespace, joined by veth pairs to a bridge in
a hub namespace: separate hosts in all but name (root only; no traffic leaves the
namespaces: nothing is attached to the root namespace). Beacons cross the veths, and the
twin check holds as on loopback."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

from platoonlab.deploy.launcher import DeployOptions, deploy

N = 3
TAG = f"p{os.getpid() % 100000}"
SUBNET = f"10.77.{os.getpid() % 250}"


def ip(*args: str, ns: str | None = None) -> str:
    cmd = (["ip", "netns", "exec", ns, "ip"] if ns else ["ip"]) + list(args)
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def counter(ns: str, dev: str, what: str) -> int:
    out = subprocess.run(["ip", "netns", "exec", ns, "cat", f"/sys/class/net/{dev}/statistics/{what}"],
                         check=True, capture_output=True, text=True).stdout
    return int(out)


@pytest.fixture(scope="module")
def namespaces():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2")
    hub, cars = f"{TAG}hub", [f"{TAG}car{i}" for i in range(N)]
    made = []
    try:
        for ns in [hub] + cars:
            ip("netns", "add", ns)
            made.append(ns)
        ip("link", "add", "br0", "type", "bridge", ns=hub)
        ip("link", "set", "br0", "up", ns=hub)
        for i, ns in enumerate(cars):
            ip("link", "add", f"{TAG}v{i}", "type", "veth", "peer", "name", f"{TAG}h{i}")
            ip("link", "set", f"{TAG}v{i}", "netns", ns)
            ip("link", "set", f"{TAG}h{i}", "netns", hub)
            ip("link", "set", f"{TAG}h{i}", "master", "br0", ns=hub)
            ip("link", "set", f"{TAG}h{i}", "up", ns=hub)
            ip("addr", "add", f"{SUBNET}.{i + 1}/24", "dev", f"{TAG}v{i}", ns=ns)
            ip("link", "set", f"{TAG}v{i}", "up", ns=ns)
    except (subprocess.CalledProcessError, OSError) as exc:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        pytest.skip(f"cannot make network namespaces here: {exc}")
    yield hub, cars
    for ns in made:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_beacons_cross_veth_pairs_between_namespaces(namespaces, tmp_path):
    hub, cars = namespaces
    peers = tmp_path / "peers.toml"
    peers.write_text("[vehicles]\n" + "".join(f'{i} = "{SUBNET}.{i + 1}:47{i:03d}"\n' for i in range(N))
                     + "[netns]\n" + "".join(f'{i} = "{ns}"\n' for i, ns in enumerate(cars)))
    before = {i: counter(ns, f"{TAG}v{i}", "rx_packets") for i, ns in enumerate(cars)}
    out = tmp_path / "run"
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=2.0, peers=peers),
           overrides=["platoon.followers=2", "leader.t_start=0.2", "leader.v_cruise=22.0", "leader.accel=2.0"],
           report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    rt = metrics["realtime"]
    assert rt["completed_step"] == 200 and all(v["steps"] == 201 for v in rt["vehicles"].values())
    # The beacons went over the veths: 200 beacons from the leader to 1 and 2, from 1 to 2.
    received = {i: counter(ns, f"{TAG}v{i}", "rx_packets") - before[i] for i, ns in enumerate(cars)}
    assert received[1] >= 200 and received[2] >= 400
    assert all(link["loss"] == 0.0 for link in rt["links"].values())
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["deploy"]["netns"] == {str(i): ns for i, ns in enumerate(cars)}
    twin = metrics["twin"]
    assert twin["rms_gap_difference"] <= 0.01
    if sum(v["skipped_steps"] for v in rt["vehicles"].values()) == 0:
        assert twin["max_gap_difference"] < 1e-9
