"""LTE-V2X Mode 4: the analytical model against its independent implementation (cv2x_reference.py)
and closed forms, the semi-persistent scheduling's selection rules, the channel's schema, and the
analytical level in both engines and a run folder."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import erf
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from platoonlab.network.cv2x import kernel
from platoonlab.network.cv2x.analytical import errors, tables
from platoonlab.network.cv2x.params import SidelinkMode4
from platoonlab.network.cv2x.propagation import pathloss_db
from tests.engine.agreement import assert_engines_agree, both_engines
from tests.helpers import model_of, run, scenario
from tests.network import cv2x_reference as ref

DISTANCES = np.arange(0.0, 501.0, 25.0)


@pytest.mark.parametrize("beta, lam", [(0.1, 10), (0.2, 20)])
def test_model_matches_the_independent_implementation(beta, lam):
    """Both from the paper's equations, the SINR distribution built two ways: within 0.2 points."""
    expected = ref.model(beta, lam, distances=DISTANCES)
    got = errors(SidelinkMode4(density=beta, rri=1.0 / lam), DISTANCES)
    for name in ("hd", "sen", "pro", "col", "pdr"):
        np.testing.assert_allclose(getattr(got, name), expected[name], atol=2e-3, err_msg=name)
    assert got.cbr == pytest.approx(expected["cbr"], rel=1e-9)
    assert got.col.max() > 0.1  # the case exercises collisions


def test_closed_forms_of_half_duplex_and_sensing():
    """dHD = lambda / 1000 (eq. 7); dSEN = (1 - dHD) P(P_t - PL(d) + X < P_sen), X ~ N(0, 3^2) (eq. 10)."""
    radio = SidelinkMode4(rri=0.05)
    d = np.array([10.0, 250.0, 400.0, 600.0])
    e = errors(radio, d)
    np.testing.assert_array_equal(e.hd, 0.02)
    # WINNER+ B1 beyond the breakpoint (4 1.5^2 5.91e9 / 3e8 = 177.3 m), written out here
    far = 40 * np.log10(d) + 7.56 - 34.6 * math.log10(1.5) + 2.7 * math.log10(5.91)
    below = 0.5 * (1 - erf((20.0 - far - (-90.5)) / (3.0 * math.sqrt(2))))
    np.testing.assert_allclose(e.sen[1:], 0.98 * below[1:], rtol=1e-12)
    assert e.sen[0] == pytest.approx(0.0, abs=1e-15) and e.pdr[-1] < 0.1 < e.pdr[1]


def test_pathloss_options():
    radio = SidelinkMode4()
    assert pathloss_db(SidelinkMode4(pathloss="highway"), 100.0) == pytest.approx(32.4 + 40 + 20 * math.log10(5.91))
    np.testing.assert_allclose(pathloss_db(radio, DISTANCES), ref.pathloss(DISTANCES), rtol=1e-12)
    free = 20 * np.log10(4 * math.pi * 100.0 * 5.91e9 / 299_792_458.0)
    assert pathloss_db(SidelinkMode4(pathloss="free-space"), 100.0) == pytest.approx(free, rel=1e-12)


def test_collisions_grow_with_density_and_rate():
    low = errors(SidelinkMode4(density=0.1), DISTANCES)
    dense = errors(SidelinkMode4(density=0.2), DISTANCES)
    fast = errors(SidelinkMode4(density=0.1, rri=0.05), DISTANCES)
    assert (dense.col[1:] > low.col[1:]).all() and (fast.col[1:] > low.col[1:]).all()
    assert dense.cbr > low.cbr and fast.cbr > low.cbr


# ------------------------------------------------------------------- semi-persistent scheduling
def reselect(radio, rsrp, heard, rssi, own, picks=40, seed=5):
    """kernel._select (run as Python) for one station at subframe 1000, ``picks`` times: rsrp (N,)
    [dBm], heard (N,) whether the SCI came within the reservation window, rssi (N,) [mW]."""
    rng = np.random.default_rng(seed)
    p = kernel.params_of(radio)
    m = kernel.new_state(p, 1, rng)
    m.rsrp[0] = rsrp
    m.sensed_at[0] = np.where(heard, 990, -1000)
    m.rssi[0] = rssi[None, :]
    m.resource[0] = own
    return np.array([kernel._select(m, p, rng, 1000, 0) for _ in range(picks)])


def test_selection_avoids_reserved_and_unmonitored_resources_and_picks_low_rssi():
    radio = SidelinkMode4()  # 100 subframes x 4 subchannels
    n = radio.resources
    rsrp = np.full(n, -200.0)
    rsrp[:100] = -80.0  # reserved above the threshold (-90.5 dBm)
    heard = np.zeros(n, bool)
    heard[:100] = True
    heard[300:310] = True  # heard, but below the threshold: available
    chosen = reselect(radio, rsrp, heard, np.arange(n, dtype=float), own=150)  # subframe 37 not monitored
    # 300 remain, 296 monitored: the 80 (20 % of 400) lowest-RSSI among them, each with equal chance
    allowed = [r for r in range(100, n) if r // 4 != 37][:80]
    assert set(chosen.tolist()) <= set(allowed)
    assert len(set(chosen.tolist())) > 20
    stale = reselect(radio, np.full(n, -50.0), np.zeros(n, bool), np.arange(n, dtype=float), own=0)
    assert set(stale.tolist()) <= set(range(4, 84))  # reservations not heard in the window: not excluded


def test_only_scis_of_the_last_period_reserve():
    """TS 36.213 14.1.1.6 step 6 at a 50 ms RRI: an SCI heard in t_m reserves t_m + 50 q, q = 1..Q, Q = 2
    only if it came in the last 50 ms (else 1, a subframe already past): at subframe 1000 those of 951-999
    exclude their resource, those of 901-950 (a neighbour that has reselected since) do not."""
    radio = SidelinkMode4(rri=0.05)  # 50 subframes x 4 subchannels, 40 candidates needed
    assert radio.reservation_horizon == 50
    p = kernel.params_of(radio)
    rng = np.random.default_rng(3)
    m = kernel.new_state(p, 1, rng)
    n = radio.resources
    m.rsrp[0] = -60.0  # every SCI above the threshold
    m.sensed_at[0] = 920  # 80 ms ago: stale
    m.sensed_at[0, :80] = 960  # subframes 0-19: heard 40 ms ago, reserved
    m.rssi[0] = np.arange(n, dtype=float)[None, :]
    m.resource[0] = n - 1  # own subframe 49: not monitored
    chosen = {kernel._select(m, p, rng, 1000, 0) for _ in range(60)}
    assert chosen <= set(range(80, 120))  # the 40 lowest-RSSI of subframes 20-48, none excluded before


def test_selection_raises_the_threshold_until_20_percent_remain():
    radio = SidelinkMode4()
    n = radio.resources
    levels = np.linspace(-89.0, -60.0, n)  # every resource reserved, -89 .. -60 dBm
    chosen = reselect(radio, levels, np.ones(n, bool), np.zeros(n), own=0)
    # -90.5 + 3 k: the first k leaving >= 80 monitored resources at or below the threshold
    k = next(k for k in range(40) if (levels[4:] <= -90.5 + 3 * k).sum() >= 80)
    assert k >= 1 and (levels[chosen] <= -90.5 + 3 * k).all()


def test_reselection_counters_follow_the_interval():
    rng = np.random.default_rng(0)
    for rri, (low, high) in ((0.1, (5, 15)), (0.05, (10, 30)), (0.02, (25, 75)), (0.5, (5, 15))):
        p = kernel.params_of(SidelinkMode4(rri=rri))
        assert (p.resel_low, p.resel_high) == (low, high)
        c = np.concatenate([kernel.new_state(p, 200, rng).counter for _ in range(20)])
        assert c.min() == low and c.max() == high


# ------------------------------------------------------------------- schema and engines
def sidelink(**channel) -> dict:
    return scenario(**{"runs": 2, "simulation.duration": 20.0,
                       "network": {"type": "beacon", "period": 0.1, "channel": {"type": "cv2x", **channel}}})


@pytest.mark.parametrize("channel, field", [({"subchannels": 3}, "subchannels"), ({"density": -5.0}, "density"),
                                            ({"keep_probability": 0.9}, "keep_probability"),
                                            ({"mode": "nr-mode3"}, "mode"), ({"pathloss": "urban"}, "pathloss")])
def test_bad_sidelink_fields_are_named(channel, field):
    with pytest.raises(InputError, match=f"test.toml: network.channel.{field}: "):
        model_of(sidelink(**channel))


def test_the_reservation_interval_is_the_beacon_period():
    data = sidelink()
    data["network"]["period"] = 0.07
    with pytest.raises(InputError, match="network.period: 0.07 s is no LTE-V2X reservation interval"):
        model_of(data)


def test_bad_sidelink_on_the_command_line_exits_2(tmp_path: Path):
    result = CliRunner().invoke(app, ["run", "cacc-sinusoid-lte-mode4", "--out", str(tmp_path / "r"),
                                      "--set", "network.channel.subchannels=3"])
    assert result.exit_code == 2 and "network.channel" in result.output and "subchannels" in result.output
    assert not (tmp_path / "r").exists()


def test_engines_agree_on_sidelink_beacons():
    data = scenario(**{"runs": 3, "simulation.duration": 30.0,
                       "spacing": {"type": "constant-distance", "distance": 150.0},
                       "network": {"type": "beacon", "period": 0.1,
                                   "channel": {"type": "cv2x", "density": 200.0}}})
    fast, reference = both_engines(model_of(data), run_keys(3, 3))
    assert_engines_agree(fast, reference)
    for name in ("sent", "delivered", "distance_sum", "latency_hist"):
        np.testing.assert_array_equal(getattr(fast.radio, name), getattr(reference.radio, name))
    pdr = fast.radio.delivered / fast.radio.sent
    assert pdr.min() < 0.8 < pdr.max()


@pytest.mark.parametrize("distance", [50.0, 300.0, 450.0])
def test_isolated_link_delivers_the_model_pdr(distance):
    data = scenario(**{"runs": 6, "simulation": {"dt": 0.01, "duration": 100.0},
                       "platoon": {"followers": 1, "lag": 0.5, "length": 4.0, "u_min": -9.0, "u_max": 2.5},
                       "spacing": {"type": "constant-distance", "distance": distance - 4.0},
                       "network": {"type": "beacon", "period": 0.1, "channel": {"type": "cv2x"}}})
    stats = run(data).radio
    n = stats.sent[0]
    assert stats.distance_sum[0] / n == pytest.approx(distance, abs=1e-6)
    expected = float(ref.model(0.1, 10, distances=[distance])["pdr"][0])
    sigma = math.sqrt(expected * (1 - expected) / n)
    assert abs(stats.delivered[0] / n - expected) < 4.5 * sigma + 2e-3, (stats.delivered[0] / n, expected)
    # (C-3): the wait for the reserved subframe, 2..101 ms uniform
    hist = stats.latency_hist[0]
    ms = np.flatnonzero(hist) * 1e-6
    assert ms.min() == pytest.approx(0.002, abs=2e-6) and ms.max() == pytest.approx(0.101, abs=2e-6)


def test_a_sidelink_run_writes_per_link_errors_and_the_pdr_plot(tmp_path: Path):
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "cacc-sinusoid-lte-mode4", "--out", str(out), "--set",
                                      "simulation.duration=10", "--set", "runs=2"])
    assert result.exit_code == 0, result.output
    network = json.loads((out / "metrics.json").read_text())["network"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["channel"] == "cv2x analytical"
    assert network["channel"] == "cv2x" and network["mode"] == "lte-mode4"
    radio = SidelinkMode4(density=0.1)
    assert network["busy_ratio"] == pytest.approx(tables(radio).errors.cbr)
    for link in network["links"]:
        lost = link["beacons"] * (1 - link["pdr"])
        assert sum(link["errors"].values()) == pytest.approx(lost, abs=1e-9)
        assert set(link["errors"]) == {"half_duplex", "below_sensing", "propagation", "collision"}
        assert 0.002 <= link["latency_p50"] <= link["latency_p99"] <= 0.1015
    figures = json.loads((out / "plots" / "figures.json").read_text())["figures"]
    assert [f["name"] for f in figures].count("pdr") == 1  # the page draws PDR(d); pdr.png with --static


# ------------------------------------------------------------------- the event level in the platoon loop
def event_platoon(runs: int, duration: float = 4.0, **changes) -> dict:
    return scenario(**{"runs": runs, "simulation": {"dt": 0.01, "duration": duration},
                       "spacing": {"type": "constant-distance", "distance": 150.0},
                       "network": {"type": "beacon", "period": 0.1,
                                   "channel": {"type": "cv2x", "level": "event", "density": 100.0}}, **changes})


def test_event_level_runs_on_the_compiled_tick_and_accounts_for_every_beacon():
    result = run(event_platoon(runs=2))
    assert result.engine == "compiled"  # network/cv2x/platoon.platoon_step, called from the tick
    s = result.radio
    np.testing.assert_array_equal(s.sent - s.delivered, s.errors.sum(axis=1))
    assert s.sent.min() == 2 * 40 and (s.delivered > 0).all()
    np.testing.assert_allclose(s.distance_sum / s.sent, [154.0, 308.0, 154.0, 462.0, 154.0])
    assert s.errors[3, 1] > 0  # the 462 m link loses beacons below the sensing threshold
    for lat in s.latency_samples:
        assert lat.size and lat.min() >= 0.001 - 1e-12 and lat.max() <= 0.102 + 1e-12
    assert 0.0 < s.busy_time / s.observed_time < 1.0


def test_event_level_batch_equals_single_runs():
    """Each run draws from its own stream: runs 0 and 1 of a batch are runs 0 and 1 alone."""
    from dataclasses import replace

    from platoonlab.engine import simulate

    model = model_of(event_platoon(runs=2, duration=2.0))
    keys = run_keys(3, 2)
    both = simulate(model, keys)
    one = [simulate(replace(model), [key]) for key in keys]
    np.testing.assert_array_equal(both.radio.delivered, one[0].radio.delivered + one[1].radio.delivered)
    np.testing.assert_array_equal(both.states, np.concatenate([one[0].states, one[1].states], axis=1))
    np.testing.assert_array_equal(both.age, np.concatenate([one[0].age, one[1].age], axis=1))
    assert (both.radio.delivered < both.radio.sent).any()  # losses happened


@pytest.mark.parametrize("channel", [{}, {"mode": "nr-mode2", "scs_khz": 60}])
def test_event_level_compiled_equals_the_numpy_loop(channel):
    """One statement of the event level (cv2x/platoon.platoon_step), both engines: the same states,
    ages, counts, errors and latency samples to the last bit, with losses of every kind."""
    data = event_platoon(runs=2, duration=3.0)
    data["network"]["channel"].update(channel, density=200.0)
    compiled = run(data)
    data["simulation"]["engine"] = "numpy"
    reference = run(data)
    assert (compiled.engine, reference.engine) == ("compiled", "numpy")
    np.testing.assert_array_equal(compiled.states, reference.states)
    np.testing.assert_array_equal(compiled.age, reference.age)
    a, b = compiled.radio, reference.radio
    for name in ("sent", "delivered", "distance_sum", "errors", "run_pdr"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.busy_time == b.busy_time and a.level == b.level == "event"
    for x, y in zip(a.latency_samples, b.latency_samples):
        np.testing.assert_array_equal(x, y)
    assert (a.errors[:, :4].sum(axis=0) > 0).sum() >= 3  # half-duplex, sensing, collisions ... happened


def test_event_level_needs_whole_subframes():
    data = event_platoon(runs=1)
    data["simulation"]["dt"] = 0.0025
    with pytest.raises(InputError, match=r"simulation.dt: 0.0025 s is not a whole number of 1 ms subframes"):
        model_of(data)


def test_an_event_level_run_folder_counts_each_error(tmp_path: Path):
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "cacc-sinusoid-lte-mode4", "--out", str(out), "--no-report", "--set",
                                      "simulation.duration=3", "--set", "network.channel.level=event"])
    assert result.exit_code == 0, result.output
    network = json.loads((out / "metrics.json").read_text())["network"]
    assert json.loads((out / "manifest.json").read_text())["channel"] == "cv2x event"
    assert network["level"] == "event" and network["errors_basis"] == "counted per beacon"
    for link in network["links"]:
        lost = link["beacons"] - round(link["beacons"] * link["pdr"])
        assert sum(link["errors"].values()) == lost
