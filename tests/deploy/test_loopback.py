"""A short deployed run on loopback: every vehicle its own process, beacons over UDP.

What is asserted holds whatever the machine's load: the folder is complete and renders,
no vehicle ever used information from a step it had not reached, the twin simulation
with the measured ages reproduces the deployed run (exactly where no step was skipped),
and the realtime figures account for every step and every miss. The figures themselves
(misses, jitter, latency) are measured, not asserted: benchmarks/deploy.py."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.deploy.launcher import DeployOptions, deploy

# 4 vehicles, 3 s; the leader accelerates from 0.3 s so that spacing errors are not zero;
# 30-50 ms emulated latency on every link (3-5 control steps).
OVERRIDES = ["platoon.followers=3", "leader.t_start=0.3", "leader.v_cruise=22.0", "leader.accel=2.0",
             "network.latency={ type = \"uniform\", low = 0.03, high = 0.05 }"]
N, K = 4, 300


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("deploy") / "run"
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=3.0), overrides=OVERRIDES, report=False)
    return out


@pytest.fixture(scope="module")
def metrics(folder) -> dict:
    return json.loads((folder / "metrics.json").read_text())


def test_folder_is_a_standard_run_folder_that_report_renders(folder):
    for name in ("timeseries.parquet", "links.parquet", "metrics.json", "manifest.json", "scenario.toml"):
        assert (folder / name).is_file(), name
    ts = pq.read_table(folder / "timeseries.parquet")
    assert ts.num_rows == N * (K + 1)
    assert np.isfinite(ts["position"].to_numpy()).all()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["engine"] == "deploy" and manifest["deploy"]["vehicles"] == list(range(N))
    result = CliRunner().invoke(app, ["report", str(folder)])
    assert result.exit_code == 0, result.output
    assert (folder / "report.html").is_file()


def test_the_page_shows_the_realtime_section_with_metrics_json_s_numbers(folder, metrics):
    from platoonlab.report.page import fmt_number

    assert CliRunner().invoke(app, ["report", str(folder)]).exit_code == 0
    page = (folder / "report.html").read_text()
    section = page[page.index("Real time"):]
    rt = metrics["realtime"]
    assert f"{rt['deadline_misses']} of {rt['steps_logged']} steps" in section
    assert f"{fmt_number(rt['jitter']['p50_ms'])} ms / {fmt_number(rt['jitter']['p99_ms'])} ms" in section
    assert f"{fmt_number(rt['beacon_latency']['p50_ms'])} ms" in section
    for name, link in rt["links"].items():  # one row per link: its name (escaped), sent, latency p50
        row = section[section.index(f"<td>{name.replace('<', '&lt;')}</td>"):]
        row = row[:row.index("</tr>")]
        assert f"<td>{link['sent']}</td>" in row and f"{fmt_number(link['latency']['p50_ms'])} ms" in row


def test_no_vehicle_used_information_from_its_future_and_emulated_latency_holds(folder):
    links = pq.read_table(folder / "links.parquet").to_pydict()
    time, gen = np.array(links["time"]), np.array(links["generation_step"])
    step = np.round(time / 0.01).astype(int)
    assert (gen <= step).all()
    # Emulated latency >= 30 ms: a beacon is usable no earlier than 30 ms after it was made,
    # so once a link has news (gen > 0) its age when used is at least that.
    fresh = gen > 0
    age = np.array(links["age"])
    assert fresh.any() and (age[fresh] >= 0.03 - 1e-6).all()


def test_twin_reproduces_the_deployed_run(metrics):
    twin = metrics["twin"]
    skipped = sum(v["skipped_steps"] for v in metrics["realtime"]["vehicles"].values())
    assert twin["followers_compared"] == [1, 2, 3]
    assert twin["rms_gap_difference"] <= 0.01  # the target, 1 cm
    if skipped == 0:  # the same arithmetic on the same information: the same numbers
        assert twin["max_gap_difference"] < 1e-9
    assert metrics["overall"]["spacing_error_max"] > 0.01  # there was something to reproduce


def test_realtime_accounts_for_every_step_and_miss(metrics):
    rt = metrics["realtime"]
    assert rt["steps_logged"] == N * (K + 1) and rt["completed_step"] == K and not rt["interrupted"]
    for v in rt["vehicles"].values():
        assert v["steps"] == K + 1
        assert v["rejected_datagrams"] == 0 and v["ignored_beacons"] == 0 and v["send_errors"] == 0
        assert len(v["missed_steps"]) == min(v["deadline_misses"], 1000)
    assert rt["deadline_misses"] == sum(v["deadline_misses"] for v in rt["vehicles"].values())
    assert set(rt["links"]) == {"1<-0", "2<-0", "2<-1", "3<-0", "3<-2"}
    for link in rt["links"].values():  # loopback loses nothing; 100 Hz beacons, one per step
        assert link["loss"] == 0.0 and link["emulated_drops"] == 0 and link["sent"] == K  # steps 0..K-1 (the last one may arrive after the end)
        assert link["latency"]["p50_ms"] is not None and link["latency"]["p50_ms"] >= 0


def test_bad_input_exits_2_and_leaves_nothing(tmp_path):
    runner = CliRunner()
    out = tmp_path / "x"
    cases = [["--vehicles", "0,9"], ["--fault", "explode:1"], ["--fault", "kill:7@1"], ["--plant", "ros2"],
             ["--peers", str(tmp_path / "missing.toml")], ["--duration", "-1"]]
    for extra in cases:
        result = runner.invoke(app, ["deploy", "deploy-lpf-loopback", "--out", str(out), "--set", "platoon.followers=2",
                                     *extra])
        assert result.exit_code == 2, (extra, result.output)
        assert len(result.output.strip().splitlines()) == 1, result.output
        assert not out.exists() and not list(tmp_path.glob(".x*"))
    result = runner.invoke(app, ["deploy", "lpf-trapezoid-prescribed", "--out", str(out)])
    assert result.exit_code == 2 and "network.type" in result.output


def test_bad_options_are_refused_before_the_model_is_built(tmp_path, monkeypatch):
    """Options checked against the loaded scenario: no model is built (nor robots awaited) for them."""
    import platoonlab.scenario.build as build

    def forbidden(*args, **kwargs):
        raise AssertionError("the model was built before a bad option was refused")

    monkeypatch.setattr(build, "build_model", forbidden)
    runner = CliRunner()
    out = tmp_path / "x"
    for extra, field in ((["--vehicles", "0,9"], "--vehicles"), (["--fault", "kill:2@1", "--vehicles", "0,1"], "--fault"),
                         (["--peers", str(tmp_path / "missing.toml")], "missing.toml")):
        result = runner.invoke(app, ["deploy", "deploy-lpf-loopback", "--out", str(out), "--set",
                                     "platoon.followers=2", *extra])
        lines = result.stderr.strip().splitlines()
        assert result.exit_code == 2 and len(lines) == 1 and field in lines[0], (extra, result.output)


def test_a_ros2_plant_refuses_speeds_no_turtlebot_drives_at_once(tmp_path):
    result = CliRunner().invoke(app, ["deploy", "deploy-lpf-loopback", "--out", str(tmp_path / "x"), "--plant",
                                      "ros2", "--set", "platoon.followers=2"])
    assert result.exit_code == 2, result.output
    line = result.stderr.strip()
    assert line.startswith("error: --plant") and "at most 0.22 m/s" in line and "reach 30 m/s" in line, line  # the trapezoid cruises at 30
    assert list(tmp_path.iterdir()) == []


def test_broadcast_on_loopback(tmp_path):
    """Every vehicle on one port, each beacon sent once to 127.255.255.255: the same run."""
    import socket

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    peers = tmp_path / "peers.toml"
    peers.write_text(f'broadcast = "127.255.255.255:{port}"\n')
    out = tmp_path / "run"
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=1.5, peers=peers),
           overrides=["platoon.followers=2", "leader.t_start=0.2", "leader.accel=2.0"], report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    links = metrics["realtime"]["links"]
    assert set(links) == {"1<-0", "2<-0", "2<-1"} and all(link["loss"] == 0.0 for link in links.values())
    # everyone hears every broadcast: vehicle 0 listens to no one, 1 not to 2, 2 to all but itself
    ignored = {v: d["ignored_beacons"] for v, d in metrics["realtime"]["vehicles"].items()}
    assert ignored["0"] >= 3 * 140 and ignored["1"] >= 2 * 140 and ignored["2"] >= 140
    assert json.loads((out / "manifest.json").read_text())["deploy"]["broadcast"] == f"127.255.255.255:{port}"
    if sum(v["skipped_steps"] for v in metrics["realtime"]["vehicles"].values()) == 0:
        assert metrics["twin"]["max_gap_difference"] < 1e-9
