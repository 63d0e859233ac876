"""The seed's junction deployed (deploy-junction-5g): one process per vehicle, a coordinator
process ordering the virtual platoon, beacons and orders over UDP on loopback with the
5G-like latency and loss emulated at each receiver.

What is asserted holds whatever the machine's load: the folder is the junction's and
renders, every vehicle got one consistent order from the coordinator, no vehicle used a
beacon from a step it had not reached, the twin (the same vehicles stepped on the logged
information) reproduces the run exactly where no step was skipped, and a vehicle killed
mid-crossing leaves the others crossing without conflict in a complete folder. Misses,
jitter and latency are measured in benchmarks/deploy.py, not asserted."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.core.errors import InputError
from platoonlab.deploy.faults import parse_fault
from platoonlab.deploy.launcher import DeployOptions, deploy

N = 3
# The vehicles closer to the junction and the CZ smaller, so that all three cross in 14 s (the last leaves the CA at ~12.1 s).
SHORT = [f"vehicles.{i}.distance=70.0" for i in range(N)] + ["junction.cz_radius=60.0"]


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    """4 s of the built-in: the three vehicles enter the CZ at 2.5 s and are ordered."""
    out = tmp_path_factory.mktemp("junction") / "run"
    deploy("deploy-junction-5g", out, DeployOptions(duration=4.0), report=True)
    return out, json.loads((out / "metrics.json").read_text())


def test_the_folder_is_a_junction_run_folder_that_report_renders(nominal):
    folder, metrics = nominal
    for name in ("timeseries.parquet", "vehicles.parquet", "baseline.parquet", "links.parquet", "metrics.json",
                 "manifest.json", "scenario.toml", "report.html"):
        assert (folder / name).is_file(), name
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["kind"] == "junction" and manifest["engine"] == "deploy"
    page = (folder / "report.html").read_text()
    assert "Real time" in page and "coordinator" in page
    result = CliRunner().invoke(app, ["report", str(folder)])
    assert result.exit_code == 0, result.output
    ts = pq.read_table(folder / "timeseries.parquet")
    assert ts.num_rows == (400 + 1) * N and np.isfinite(ts["distance_to_ca"].to_numpy()).all()
    assert {"conflicts", "min_crossing_gap", "cleared"} <= set(metrics["overall"])
    links = pq.read_table(folder / "links.parquet")
    assert links.num_rows == 401 * N * (N - 1) and np.isfinite(links["age"].to_numpy()).all()


def test_every_vehicle_uses_one_order_from_the_coordinator(nominal):
    folder, metrics = nominal
    coordinator = metrics["realtime"]["coordinator"]
    assert coordinator["exit_code"] == 0 and coordinator["orders"]
    last = coordinator["orders"][-1]["members"]
    assert sorted(m[1] for m in last) == list(range(N))  # ranks 0..N-1, each vehicle once
    assert sorted(m[0] for m in last) == list(range(N))
    ts = pq.read_table(folder / "timeseries.parquet").to_pydict()
    rank = np.array(ts["rank"]).reshape(-1, N)
    final = {m[0]: m[1] for m in last}
    for i in range(N):
        got = rank[:, i][rank[:, i] >= 0]
        assert got.size and (got == final[i]).all()  # a rank once given never changes
        # ranked from a beacon that showed it inside the CZ (150 m): not before 2.5 s
        first = coordinator["per_vehicle"][str(i)]["rank_used_from_step"]
        assert 250 <= first < 400
        assert coordinator["per_vehicle"][str(i)]["order_delay_s"] >= 0.0


def test_no_beacon_from_the_future_and_the_emulated_latency_holds(nominal):
    folder, _ = nominal
    links = pq.read_table(folder / "links.parquet").to_pydict()
    gen, time = np.array(links["generation_step"]), np.array(links["time"])
    step = np.round(time / 0.01)
    assert (gen <= step).all()
    fresh = gen > 0  # a beacon received (generation step 0: the initial formation, known at start)
    age = np.array(links["age"])[fresh]
    assert age.min() >= 0.01 - 1e-3  # the scenario's latency is 10-50 ms, emulated at the receiver


def test_the_twin_reproduces_the_deployed_junction(nominal):
    _, metrics = nominal
    twin, rt = metrics["twin"], metrics["realtime"]
    assert twin["vehicles_compared"] == list(range(N))
    skipped = sum(v["skipped_steps"] for v in rt["vehicles"].values())
    if skipped == 0:  # the same information and the same law: the same trajectories, to the bit
        assert twin["rms_position_difference"] == 0.0
    else:
        assert twin["rms_position_difference"] < 0.05


@pytest.mark.slow
def test_killing_a_vehicle_mid_crossing_leaves_the_others_crossing(tmp_path):
    out = tmp_path / "kill"
    deploy("deploy-junction-5g", out, DeployOptions(duration=14.0, faults=[parse_fault("kill:2@4", N)]),
           overrides=SHORT, report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    rt = metrics["realtime"]
    assert rt["exit_codes"]["2"] == -signal.SIGKILL and rt["applied"][0]["fault"] == "kill:2@4"
    assert rt["running"]["vehicles_to_the_end"] == [0, 1]
    occupancy = {o["vehicle"]: o for o in metrics["occupancy_run0"]}
    assert occupancy[0]["ca_exit"] is not None and occupancy[1]["ca_exit"] is not None  # both crossed
    assert metrics["overall"]["conflicts"] == 0 and metrics["overall"]["min_crossing_gap"] > 0
    ts = pq.read_table(out / "timeseries.parquet").to_pydict()
    x = np.array(ts["distance_to_ca"]).reshape(-1, N)
    last = rt["vehicles"]["2"]["last_step"]
    assert 300 < last <= 410  # killed at 4 s: its log ends at its last flush (every 25 steps) around then
    assert np.isnan(x[last + 1:, 2]).all() and np.isfinite(x[:, :2]).all()
    assert metrics["twin"]["vehicles_compared"] == [0, 1] and metrics["twin"]["rms_position_difference"] is not None


def test_what_the_junction_cannot_deploy_is_refused_naming_the_field(tmp_path):
    out = tmp_path / "x"
    cases = [("junction-seed-5g", [], DeployOptions(), "simulation.record_period"),
             ("deploy-junction-5g", [], DeployOptions(plant="sumo"), "--plant"),
             ("deploy-junction-5g", [], DeployOptions(faults=[parse_fault("reorder:1", N)]), "--fault"),
             ("deploy-junction-5g", [], DeployOptions(vehicles=[0, 1]), "--vehicles"),
             ("deploy-junction-5g", ["detection={delta=0.5}"], DeployOptions(), "detection"),
             ("deploy-junction-5g", ["control.type=\"uncoordinated\""], DeployOptions(), "control.type"),
             ("deploy-junction-5g", ["vehicles=[{arm=\"S\", turn=\"straight\", distance=100.0}]"], DeployOptions(),
              "vehicles"),
             ("deploy-junction-5g", [], DeployOptions(sign=True), "--sign")]
    for name, overrides, options, field in cases:
        with pytest.raises(InputError) as exc:
            deploy(name, out, options, overrides=overrides, report=False)
        assert exc.value.field == field, (name, overrides, str(exc.value))
        assert not out.exists()


def test_the_cli_refuses_with_one_line_and_exit_2(tmp_path):
    out = tmp_path / "x"
    result = CliRunner().invoke(app, ["deploy", "deploy-junction-5g", "--out", str(out), "--fault", "reorder:1"])
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1 and "--fault" in result.output
    assert not out.exists()
