"""The junction over a radio channel's analytical level (LTE-V2X Mode 4, NR-V2X Mode 2, 4G/5G Uu):
distances between the vehicles' points on their roads, the model's delivery, the run folder."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.junction.kind import KIND
from platoonlab.network.cellular.latency import law
from platoonlab.network.cv2x.analytical import errors
from platoonlab.scenario.build import cellular_params
from platoonlab.scenario.load import load

runner = CliRunner()


def crossing(name: str, *overrides: str):
    loaded = load(name, ["simulation.duration=30", "simulation.record_period=0.01", *overrides])
    execution = KIND.execute(loaded, sink=_NoTables())
    return loaded, execution


class _NoTables:
    def accepts(self, name):
        return False


def beacon_distances(loaded, execution, receiver: int, sender: int) -> np.ndarray:
    """Distances [m] at each of ``sender``'s beacons between the S (x = w/2, y = -L + s) and W
    (x = -L + s, y = -w/2) straight routes, written from the junction's layout by hand (arm length L,
    lane width w; both routes straight lines through the CA)."""
    res = execution.result.results[0]
    model = KIND.build(loaded)
    period, phase = model.network.period_steps, model.network.phase_steps
    steps = np.arange(phase[sender], res.s.shape[0], period)
    L, w = loaded.scenario.junction.arm_length, loaded.scenario.junction.lane_width
    routes = [v.route.name for v in res.vehicles]
    assert (routes[receiver], routes[sender]) == ("S-straight", "W-straight")
    s_s, s_w = res.s[steps, 0, receiver], res.s[steps, 0, sender]
    assert s_s.max() < 2 * L and s_w.max() < 2 * L  # still on their routes (not clipped at the end)
    return np.hypot(w / 2 - (-L + s_w), (-L + s_s) - (-w / 2))


def link(metrics: dict, receiver: int, sender: int) -> dict:
    (found,) = [x for x in metrics["network"]["links"] if (x["receiver"], x["sender"]) == (receiver, sender)]
    return found


@pytest.mark.parametrize("mode", ["lte-mode4", "nr-mode2"])
def test_sidelink_distances_are_those_between_the_roads_and_delivery_follows_the_model(mode):
    loaded, execution = crossing(f"junction-seed-{mode}")
    metrics = execution.metrics
    d = beacon_distances(loaded, execution, 0, 1)
    entry = link(metrics, 0, 1)
    # The vehicles are timed to reach the CA together: along their own roads they stay within a few
    # metres (|x_j - x_i|, the platoon's distance), on the plane 0-255 m apart.
    assert entry["beacons"] == d.size and d.max() > 200.0
    assert entry["distance_mean"] == pytest.approx(d.mean(), rel=1e-12)
    # Every beacon of every link is delivered with the model's PDR(d) at its distance (GM eq. 6): the
    # pooled count within 4.5 standard deviations of its Poisson-binomial law.
    radio = KIND.build(loaded).network.radio
    p = errors(radio, d).pdr
    delivered = entry["pdr"] * entry["beacons"]
    assert abs(delivered - p.sum()) <= 4.5 * np.sqrt((p * (1 - p)).sum()) + 1e-9
    assert metrics["network"]["channel"] == "cv2x" and metrics["network"]["mode"] == mode
    assert metrics["network"]["busy_ratio"] == pytest.approx(errors(radio, [0.0]).cbr)
    for x in metrics["network"]["links"]:  # (C-3): 2 slots .. the period + 1 slot
        assert radio.slot - 1e-6 <= x["latency_p50"] <= x["latency_p99"] <= 0.1 + radio.slot + 1e-6
        assert sum(x["errors"].values()) == pytest.approx(x["beacons"] * (1 - x["pdr"]), abs=1e-9)
    assert metrics["overall"]["conflicts"] == 0
    assert metrics["per_run"][0]["pdr"] == pytest.approx(
        sum(x["pdr"] * x["beacons"] for x in metrics["network"]["links"])
        / sum(x["beacons"] for x in metrics["network"]["links"]), rel=1e-12)


def test_cellular_uu_delivers_the_harq_law_at_every_distance():
    loaded, execution = crossing("junction-seed-cellular-uu")
    network = execution.metrics["network"]
    assert network["channel"] == "cellular-uu"
    spec = loaded.scenario.network.channel
    uu = law(cellular_params(spec, None))
    sent = sum(x["beacons"] for x in network["links"])
    delivered = sum(x["pdr"] * x["beacons"] for x in network["links"])
    assert abs(delivered - uu.pdr * sent) <= 4.5 * np.sqrt(sent * uu.pdr * (1 - uu.pdr)) + 1.0
    for x in network["links"]:  # (U-1) with the LTE defaults: 20-70 ms
        assert 0.02 - 1e-6 <= x["latency_p50"] <= x["latency_p99"] <= 0.07 + 1e-6


@pytest.mark.parametrize("level", ["event", "frame"])
def test_the_medium_levels_are_refused_naming_the_field(level):
    name, extra = (("junction-seed-lte-mode4", []) if level == "event" else
                   ("junction-seed-5g", ["--set", 'network.channel={type="80211p",level="frame"}',
                                         "--set", 'network.latency={type="constant",value=0.0}',
                                         "--set", 'network.loss={type="none"}']))
    result = runner.invoke(app, ["validate", name, "--set", f"network.channel.level={level}", *extra])
    assert result.exit_code == 2, result.output
    assert "network.channel.level" in result.output and "analytical level only" in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_a_sidelink_junction_folder_has_its_network_and_pdr_figure(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", "junction-seed-nr-mode2", "--out", str(out), "--set",
                                 "simulation.duration=25"])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "manifest.json").read_text())["channel"] == "cv2x analytical"
    network = json.loads((out / "metrics.json").read_text())["network"]
    assert network["mode"] == "nr-mode2" and len(network["links"]) == 6
    figures = json.loads((out / "plots" / "figures.json").read_text())["figures"]
    assert [f["name"] for f in figures].count("pdr") == 1 and not (out / "plots" / "pdr.png").exists()
    assert "NR-V2X Mode 2 beacons" in json.dumps(figures)
    result = runner.invoke(app, ["report", str(out), "--static"])
    assert result.exit_code == 0, result.output
    assert (out / "plots" / "pdr.png").is_file() and 'plots/pdr.png' in (out / "report.html").read_text()
