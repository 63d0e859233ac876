"""The built-in density sweep (cacc-density-sweep, issue 30): one campaign over 802.11p, LTE-V2X Mode 4 and
NR-V2X Mode 2 against traffic density, on a reduced grid (two densities, 5 s, one run a point); the axis
of tables followed by a key inside them; 802.11p's background traffic from a density."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from typer.testing import CliRunner

from platoonlab.campaign.grid import check_axes, make_axis
from platoonlab.cli import app
from platoonlab.core.errors import InputError
from platoonlab.scenario.build import traffic
from tests.helpers import model_of, scenario

CHANNELS = '{type="80211p",level="frame"},{type="cv2x",mode="lte-mode4"},{type="cv2x",mode="nr-mode2"}'


def test_the_density_sweep_compares_three_channels(tmp_path: Path):
    out = tmp_path / "sweep"
    result = CliRunner().invoke(app, ["sweep", "cacc-density-sweep", "--out", str(out), "--jobs", "1", "--runs", "1",
                                      "--set", "simulation.duration=5", "--vary", f"network.channel={CHANNELS}",
                                      "--vary", "network.channel.density=25,200"])
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader((out / "summary.csv").open()))
    pdr = {(r["network.channel"], float(r["network.channel.density"])): float(r["pdr_mean"]) for r in rows}
    assert len(pdr) == 6
    for channel in {c for c, _ in pdr}:  # every channel delivers less in denser traffic
        assert pdr[(channel, 200.0)] < pdr[(channel, 25.0)] <= 1.0, (channel, pdr)
    frame = next(c for c in {c for c, _ in pdr} if "80211p" in c)
    assert pdr[(frame, 200.0)] < 0.9  # 600 stations contending: CSMA/CA collisions and interference
    for name in ("pdr", "spacing_error_max"):
        assert (out / "plots" / f"{name}-vs-network_channel_density.png").stat().st_size > 10_000
    page = (out / "report.html").read_text()
    assert "pdr against network.channel.density" in page and "one line per value of the other parameters" in page


def test_an_axis_of_tables_then_a_key_inside_them():
    tables = make_axis("network.channel", [{"type": "cv2x"}, {"type": "80211p"}], "--vary network.channel")
    density = make_axis("network.channel.density", [25.0, 50.0], "--vary network.channel.density")
    check_axes([tables, density], zipped=False)  # allowed: the key is set in each table
    with pytest.raises(InputError, match="a key inside an axis of tables comes after it"):
        check_axes([density, tables], zipped=False)
    scalars = make_axis("network.period", [0.1, 0.2], "--vary network.period")
    inner = make_axis("network.period.x", [1, 2], "--vary network.period.x")
    with pytest.raises(InputError, match="overlaps --vary network.period"):
        check_axes([scalars, inner], zipped=False)


def test_background_traffic_of_a_density():
    stations = traffic(100.0, (-1000.0, 2000.0), 0.1, 200)
    assert len(stations) == 300
    assert stations[0].x == pytest.approx(-995.0) and stations[-1].x == pytest.approx(1995.0)
    assert {s.rate for s in stations} == {10.0} and {s.size for s in stations} == {200}
    assert traffic(0.0, (-1000.0, 2000.0), 0.1, 200) == ()
    data = scenario(**{"network": {"type": "beacon", "period": 0.1,
                                   "channel": {"type": "80211p", "level": "frame", "density": 50.0}}})
    assert len(model_of(data).network.radio.background) == 150
    data["network"]["channel"]["level"] = "analytical"
    with pytest.raises(InputError, match=r"test.toml: network.channel.density: background vehicles need level"):
        model_of(data)


def test_an_unknown_metric_to_plot_in_the_sweep_table_exits_2(tmp_path: Path):
    import tomli_w

    data = scenario(**{"runs": 1, "simulation.duration": 1.0})
    data["sweep"] = {"vary": {"network.period": [0.1, 0.2]}, "plot": ["pdr", "nope"]}
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out"), "--jobs", "1"])
    assert result.exit_code == 2 and "sweep.plot: unknown metric 'nope'" in result.output, result.output
    assert not (tmp_path / "out").exists()
