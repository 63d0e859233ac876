"""What a run over 802.11p writes: metrics.json ``network`` (one entry per link, the busy
ratio), the manifest's channel, the PDR figure in the report; nothing of it otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.network.radio.phy import airtime

runner = CliRunner()


def run_folder(name: str, out: Path, *overrides: str, report: bool = True) -> Path:
    sets = [x for o in ("simulation.duration=5", *overrides) for x in ("--set", o)]
    result = runner.invoke(app, ["run", name, "--out", str(out), *sets, *([] if report else ["--no-report"])])
    assert result.exit_code == 0, result.output
    return out


def test_an_80211p_run_writes_per_link_metrics_and_the_pdr_plot(tmp_path: Path):
    out = run_folder("lpf-trapezoid-80211p", tmp_path / "run", "runs=2")
    network = json.loads((out / "metrics.json").read_text())["network"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["channel"] == "80211p analytical" and manifest["engine"] == "compiled"
    assert network["level"] == "analytical"
    assert network["busy_ratio"] == 8 * airtime(236) / 0.1  # (A-3)'s rho: 8 vehicles at 10 Hz
    links = network["links"]
    assert len(links) == 1 + 2 * 6  # L-P-F over 7 followers
    pairs = {(x["receiver"], x["sender"]) for x in links}
    assert (1, 0) in pairs and (7, 0) in pairs and (7, 6) in pairs
    for x in links:
        assert x["beacons"] == 2 * ((500 - x["sender"]) // 10 + 1)  # steps j, j + 10, ... <= 500; two runs
        assert 0.99 <= x["pdr"] <= 1.0 and 0 < x["distance_mean"] < 70
        assert 0.00041 < x["latency_p50"] <= x["latency_p99"] < 0.001
    # The page draws each link's PDR at its mean distance over PDR(d); the PNG when asked.
    figures = json.loads((out / "plots" / "figures.json").read_text())["figures"]
    (pdr,) = [f for f in figures if f["name"] == "pdr"]
    curve, points = pdr["data"]
    got = np.array(sorted(zip(points["x"], points["y"])))
    want = np.array(sorted((x["distance_mean"], x["pdr"]) for x in links))
    assert got.shape == want.shape
    np.testing.assert_allclose(got[:, 0], want[:, 0], atol=0.005)  # 4 digits of the page: 0.01 m
    np.testing.assert_allclose(got[:, 1], want[:, 1], atol=0.0005)  # and 0.001
    # the isolated link's PDR(d), falling with distance, about each link's delivered fraction
    cx, cy = np.array(curve["x"]), np.array(curve["y"])
    assert cx[0] <= want[:, 0].min() and cx[-1] >= want[:, 0].max() and np.all(np.diff(cy) <= 1e-3)
    np.testing.assert_allclose(np.interp(want[:, 0], cx, cy), want[:, 1], atol=0.02)
    assert 'id="fig-pdr"' in (out / "report.html").read_text() and not (out / "plots" / "pdr.png").exists()
    assert runner.invoke(app, ["report", str(out), "--static"]).exit_code == 0
    assert (out / "plots" / "pdr.png").is_file() and "plots/pdr.png" in (out / "report.html").read_text()


def test_a_stochastic_run_has_no_network_entry(tmp_path: Path):
    out = run_folder("lpf-trapezoid-bernoulli", tmp_path / "run", report=False)
    assert "network" not in json.loads((out / "metrics.json").read_text())
    assert json.loads((out / "manifest.json").read_text())["channel"] == "stochastic"
    from platoonlab.report.radio import write_pdr_plot

    assert write_pdr_plot(out) is None and not (out / "plots" / "pdr.png").exists()
