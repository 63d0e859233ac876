"""4G/5G beacons through the base station (network/cellular/): the latency law against its
closed-form mean and bounds, the HARQ delivery (U-2), a measured trace replacing the law, bad
input exiting 2, both engines alike, and the run folder's network entry."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from platoonlab.network.cellular.latency import law
from platoonlab.network.cellular.params import CellularUu
from platoonlab.network.radio.stats import _hist_quantiles
from tests.engine.agreement import assert_engines_agree, both_engines
from tests.helpers import model_of, run, scenario


def mean_retransmissions(b: float, n: int) -> float:
    return sum(r * b**r * (1 - b) for r in range(n)) / (1 - b**n)


@pytest.mark.parametrize("radio", [CellularUu(), CellularUu(sr_period=0.005, bler=0.3, load=0.8, tti=0.0005,
                                                            harq_rtt=0.002, core_latency=0.002)])
def test_latency_law_mean_and_bounds(radio):
    """E[L] = T_sr / 2 + D_grant + K2 + TTI + E[R_ul] T_harq + C + s / (1 - rho) + TTI / 2 + TTI
    + E[R_dl] T_harq; its least value the fixed part."""
    q = law(radio).quantiles
    levels = np.linspace(0, 1, q.size)
    mean = float(np.sum((q[1:] + q[:-1]) / 2 * np.diff(levels)))
    expected = (radio.sr_period / 2 + radio.grant_delay + radio.k2 + radio.tti
                + mean_retransmissions(radio.bler, radio.max_transmissions) * radio.harq_rtt
                + radio.core_latency + radio.service / (1 - radio.load) + 1.5 * radio.tti
                + mean_retransmissions(radio.dl_bler, radio.max_transmissions) * radio.harq_rtt)
    assert mean == pytest.approx(expected, rel=5e-3)
    fixed = radio.grant_delay + radio.k2 + 2 * radio.tti + radio.core_latency
    assert fixed <= q[0] < fixed + 2e-4
    assert law(radio).pdr == pytest.approx((1 - radio.bler**4) * (1 - radio.dl_bler**4))


def uu(runs: int = 4, **channel) -> dict:
    return scenario(**{"runs": runs, "simulation.duration": 50.0,
                       "network": {"type": "beacon", "period": 0.1, "channel": {"type": "cellular-uu", **channel}}})


def test_harq_delivery_and_latency_in_the_loop():
    stats = run(uu(bler=0.5, dl_bler=0.5, max_transmissions=2)).radio
    expected = 0.75 * 0.75  # (U-2)
    n = stats.sent.sum()
    assert abs(stats.delivered.sum() / n - expected) < 4.5 * math.sqrt(expected * (1 - expected) / n)
    q = law(CellularUu(bler=0.5, dl_bler=0.5, max_transmissions=2)).quantiles
    p50, p99 = _hist_quantiles(stats.latency_hist[0], (0.5, 0.99))
    assert p50 == pytest.approx(q[1000], abs=1.5e-3) and p99 == pytest.approx(q[1980], abs=3e-3)


def test_a_measured_trace_replaces_the_law(tmp_path: Path):
    rng = np.random.default_rng(2)
    values = 0.03 + rng.gamma(2.0, 0.01, 500)
    (tmp_path / "uu.csv").write_text("time,latency\n" + "".join(f"{i * 0.1:.1f},{v:.6f}\n"
                                                                 for i, v in enumerate(values)))
    stats = run(uu(trace="uu.csv"), base_dir=tmp_path).radio
    p50, p99 = _hist_quantiles(stats.latency_hist[0], (0.5, 0.99))
    assert p50 == pytest.approx(np.quantile(values, 0.5), abs=2e-3)
    assert p99 == pytest.approx(np.quantile(values, 0.99), abs=6e-3)


def test_bad_cellular_input_is_named(tmp_path: Path):
    with pytest.raises(InputError, match="network.channel.load"):
        model_of(uu(load=1.0))
    with pytest.raises(InputError, match="network.channel.trace: cannot read latency trace"):
        model_of(uu(trace="missing.csv"), base_dir=tmp_path)


def test_engines_agree_on_cellular_beacons():
    fast, reference = both_engines(model_of(uu(runs=3, bler=0.4, dl_bler=0.4, max_transmissions=2)), run_keys(3, 3))
    assert_engines_agree(fast, reference)
    for name in ("sent", "delivered", "latency_hist"):
        np.testing.assert_array_equal(getattr(fast.radio, name), getattr(reference.radio, name))


def test_a_cellular_run_folder(tmp_path: Path):
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "cacc-sinusoid-lte-mode4", "--out", str(out), "--set",
                                      "simulation.duration=5", "--set", 'network.channel={type="cellular-uu"}'])
    assert result.exit_code == 0, result.output
    network = json.loads((out / "metrics.json").read_text())["network"]
    assert json.loads((out / "manifest.json").read_text())["channel"] == "cellular-uu analytical"
    assert network["channel"] == "cellular-uu" and network["busy_ratio"] == 0.5
    assert all(0.02 <= x["latency_p50"] <= x["latency_p99"] < 0.1 for x in network["links"])
    figures = json.loads((out / "plots" / "figures.json").read_text())["figures"]
    assert [f["name"] for f in figures].count("pdr") == 1  # the page draws PDR(d); pdr.png with --static
