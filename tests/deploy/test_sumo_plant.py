"""`--plant sumo`: one SUMO server, each vehicle process a TraCI client moving its own
vehicle (deploy/plant_sumo.py). With the plexe-euler integrator SUMO's CC model and the
native engine are the same arithmetic (docs/plexe.md), so the twin check, the native engine
on the measured information, reproduces the deployed SUMO world to the last bits."""

from __future__ import annotations

import json

import pytest

from platoonlab.core.errors import InputError
from platoonlab.deploy.launcher import DeployOptions, deploy

OVERRIDES = ["platoon.followers=3", "leader.t_start=0.3", "leader.v_cruise=22.0", "leader.accel=2.0",
             "simulation.integrator=plexe-euler"]


def test_vehicles_in_one_sumo_world_are_their_twin(tmp_path):
    out = tmp_path / "run"
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=3.0, plant="sumo"), overrides=OVERRIDES, report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    rt, twin = metrics["realtime"], metrics["twin"]
    assert rt["completed_step"] == 300 and not rt["interrupted"]
    assert twin["followers_compared"] == [1, 2, 3]
    skipped = sum(v["skipped_steps"] for v in rt["vehicles"].values())
    if skipped == 0:  # every step moved by SUMO under the command the law gave
        assert twin["max_gap_difference"] < 1e-9
    assert twin["rms_gap_difference"] <= 0.01
    assert metrics["overall"]["spacing_error_max"] > 0.01  # the leader accelerated: something to reproduce
    assert (out / "vehicles" / "sumo" / "fcd.xml").stat().st_size > 0  # SUMO's own record of the run
    assert json.loads((out / "manifest.json").read_text())["deploy"]["plant"] == "sumo"


def test_the_sumo_plant_runs_the_whole_platoon_here(tmp_path):
    with pytest.raises(InputError) as err:
        deploy("deploy-lpf-loopback", tmp_path / "x", DeployOptions(duration=1.0, plant="sumo", vehicles=[0, 1]),
               overrides=OVERRIDES, report=False)
    assert err.value.field == "--vehicles" and not (tmp_path / "x").exists()
