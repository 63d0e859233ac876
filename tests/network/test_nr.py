"""NR-V2X Mode 2 (network/cv2x/nr.py on Mode 4's SB-SPS code): the numerology and its closed forms, the
selection window and NR's pick among all that remain, properties of both levels that can fail (PDR
against distance, half-duplex against rate, collisions against density, latency against the slot), NR
against LTE where the model says they agree, and the mode's bad input."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from platoonlab.network.cv2x import kernel
from platoonlab.network.cv2x.analytical import errors
from platoonlab.network.cv2x.bler import CURVES
from platoonlab.network.cv2x.event import error_rates, highway_experiment
from platoonlab.network.cv2x.nr import SidelinkNrMode2
from platoonlab.network.cv2x.params import SidelinkMode4
from tests.engine.agreement import assert_engines_agree, both_engines
from tests.helpers import model_of, run, scenario

DISTANCES = np.arange(0.0, 501.0, 25.0)


@dataclass(frozen=True)
class NrOnLteCurve(SidelinkNrMode2):
    """NR Mode 2 with LTE's BLER curve of 10 RBs (QPSK r 0.7) instead of its LDPC one (nr_link.py): what
    remains are the numerology, the resources and the pick."""

    @property
    def bler_curve(self) -> tuple:
        return CURVES["qpsk-r0.7"]


# ------------------------------------------------------------------- numerology and the model
@pytest.mark.parametrize("scs, slot, subchannels", [(15, 1e-3, 5), (30, 0.5e-3, 2), (60, 0.25e-3, 1)])
def test_numerology_of_a_10_mhz_carrier(scs, slot, subchannels):
    """TS 38.211 4.2: slot = 1 ms / 2^mu; TS 38.101-1 Table 5.3.2-1: 52, 24, 11 PRBs in 10 MHz, sub-channels
    of 10 PRBs: 5, 2, 1; (N-2): noise over 10 PRBs of SCS x 12 against LTE's 10 RBs of 180 kHz."""
    data = scenario(**{"network": {"type": "beacon", "period": 0.1,
                                   "channel": {"type": "cv2x", "mode": "nr-mode2", "scs_khz": scs}}})
    radio = model_of(data).network.radio
    assert radio.slot == pytest.approx(slot, rel=1e-15) and radio.subchannels == subchannels
    assert radio.rri_slots == round(0.1 / slot) and radio.resources == radio.rri_slots * subchannels
    lte = SidelinkMode4()
    assert radio.noise_dbm - lte.noise_dbm == pytest.approx(10 * math.log10(scs / 15), abs=1e-12)
    assert radio.mode == "nr-mode2" and radio.reselection == (5, 15)


def test_half_duplex_is_the_rate_times_the_slot():
    """GM eq. 7 with NR's slot: dHD = lambda x 2^-mu ms."""
    for scs in (15, 30, 60):
        for rri in (0.1, 0.05, 0.02):
            e = errors(SidelinkNrMode2(scs_khz=scs, rri=rri, subchannels=1), [100.0])
            assert e.hd[0] == pytest.approx((1 / rri) * 1e-3 * 15 / scs, rel=1e-12)


def test_model_of_nr_at_lte_numerology_is_lte_model():
    """GM's collision term p_sim = p_s Cc / Nc^2 with Cc = Ca (Nc / Na)^2 (eq. 23, 26) is p_s Ca / Na^2: the
    model's pick is uniform over the available resources, NR's rule (and LTE's approximated). At 15 kHz with
    LTE's 4 sub-channels of 10 PRBs (noise, slot, N equal) and LTE's BLER curve the two modes' models are one;
    with its own LDPC curve NR's propagation errors differ."""
    for beta, rri in ((0.1, 0.1), (0.2, 0.05)):
        own = errors(SidelinkNrMode2(density=beta, rri=rri, scs_khz=15, subchannels=4), DISTANCES)
        nr = errors(NrOnLteCurve(density=beta, rri=rri, scs_khz=15, subchannels=4), DISTANCES)
        lte = errors(SidelinkMode4(density=beta, rri=rri), DISTANCES)
        for name in ("hd", "sen", "pro", "col"):
            np.testing.assert_allclose(getattr(nr, name), getattr(lte, name), rtol=1e-12, atol=1e-15)
        assert nr.cbr == lte.cbr == own.cbr
        assert np.abs(own.pro - lte.pro).max() > 0.005


def test_model_pdr_decreases_with_distance_and_density():
    light = errors(SidelinkNrMode2(density=0.1), np.arange(0.0, 1001.0, 10.0))
    assert (np.diff(light.pdr) <= 1e-12).all() and light.pdr[0] > 0.95 > 0.1 > light.pdr[-1]
    dense = errors(SidelinkNrMode2(density=0.3), np.arange(0.0, 1001.0, 10.0))
    assert (dense.col[1:] > light.col[1:]).all() and dense.cbr > light.cbr
    assert (dense.pdr[1:50] < light.pdr[1:50]).all()  # 10-490 m


def test_a_smaller_window_collides_more():
    """(N-3): T2 = 20 ms leaves N = 40 x 2 resources of the 200 x 2 of a 100 ms window."""
    wide, short = SidelinkNrMode2(density=0.1), SidelinkNrMode2(density=0.1, t2=0.02)
    assert short.resources == 40 * 2 and wide.resources == 200 * 2
    assert (errors(short, DISTANCES[1:]).col > errors(wide, DISTANCES[1:]).col).all()


# ------------------------------------------------------------------- NR's resource selection
def reselect(radio, rsrp, heard, rssi, own, t=1000, picks=200, seed=5):
    """kernel._select (run as Python) for one station at slot t, ``picks`` times."""
    rng = np.random.default_rng(seed)
    p = kernel.params_of(radio)
    m = kernel.new_state(p, 1, rng)
    m.rsrp[0] = rsrp
    m.sensed_at[0] = np.where(heard, t - 10, -100_000)
    m.rssi[0] = rssi[None, :]
    m.resource[0] = own
    return np.array([kernel._select(m, p, rng, t, 0) for _ in range(picks)])


def test_nr_picks_among_all_that_remain_not_the_lowest_rssi():
    radio = SidelinkNrMode2()  # 200 slots x 2 sub-channels
    n = radio.resources
    rsrp = np.full(n, -200.0)
    rsrp[:100] = -80.0  # reserved above the threshold
    heard = np.zeros(n, bool)
    heard[:100] = True
    chosen = reselect(radio, rsrp, heard, np.arange(n, dtype=float), own=2 * 120)  # own slot 120
    assert set(chosen.tolist()) <= set(range(100, n)) - {240, 241}
    # LTE would take the 80 lowest-RSSI (100..179); NR takes any of the 298 left
    assert chosen.max() >= 300 and len(set(chosen.tolist())) > 100


def test_nr_selection_stays_in_the_window_and_raises_the_threshold_to_x():
    radio = SidelinkNrMode2(t2=0.02, min_candidates=0.5)  # T1 = 1, T2 = 40 slots of 0.5 ms
    n_all = radio.rri_slots * radio.subchannels
    t = 1000  # slot 1000 % 200 = 0; the window: slots 1..40
    levels = np.linspace(-89.0, -60.0, n_all)  # every resource reserved
    chosen = reselect(radio, levels, np.ones(n_all, bool), np.zeros(n_all), own=0, t=t)
    slots = chosen // radio.subchannels
    assert slots.min() >= 1 and slots.max() <= 40
    window = np.arange(2, 82)  # the window's 80 resources
    k = next(k for k in range(40) if (levels[window] <= -90.5 + 3 * k).sum() >= 40)  # X = 50 % of 80
    assert k >= 1 and (levels[chosen] <= -90.5 + 3 * k).all()


def test_reselection_counter_below_100_ms():
    """TS 38.321 5.22.1.1: U{5 x 100 / max(20, P) .. 15 x 100 / max(20, P)}."""
    assert SidelinkNrMode2(rri=0.03).reselection == (17, 50)
    assert SidelinkNrMode2(rri=0.01).reselection == (25, 75)
    assert SidelinkNrMode2(rri=0.05).reselection == (10, 30)


# ------------------------------------------------------------------- the event level's properties
def highway(radio, seed=3, duration=3.0):
    return highway_experiment(radio, runs=1, duration=duration, seed=seed, warmup=1.0)


def test_event_pdr_decreases_with_distance_and_collisions_grow_with_density():
    low = error_rates(highway(SidelinkNrMode2(density=0.1)))
    high = error_rates(highway(SidelinkNrMode2(density=0.2)))
    for rates in (low, high):  # 25-50 m, 150-175 m, 300-325 m, 450-475 m
        pdr = rates["pdr"][[1, 6, 12, 18]]
        assert (np.diff(pdr) < 0).all(), pdr
    assert high["col"][2:].mean() > 1.5 * low["col"][2:].mean() > 0.01


def test_event_half_duplex_grows_with_the_rate():
    """The model's HD share lambda x slot, 0.5 % at 10 Hz and 1 % at 20 Hz (0.5 ms slots), bounds the event
    level's: sensing steers a vehicle away from the slots its neighbours hold (one of the two sub-channels
    is left there), so the share is lower (LTE's event level too, docs/network.md), and grows with the rate
    (measured 0.29 % and 0.55 %)."""
    slow = error_rates(highway(SidelinkNrMode2(density=0.1)))["hd"].mean()
    fast = error_rates(highway(SidelinkNrMode2(density=0.1, rri=0.05)))["hd"].mean()
    assert 0.001 < slow < 0.005 and fast < 0.01
    assert fast > 1.6 * slow, (slow, fast)


def test_a_shorter_slot_gives_a_lower_latency_at_equal_load():
    """Equal load: 100 veh/km at 10 Hz on 400 resources per 100 ms (15 kHz x 4, 60 kHz x 1 sub-channels).
    A beacon waits k slots, k 1..P, and takes its slot: 2 .. 101 ms at 15 kHz, 0.5 .. 100.25 ms at 60 kHz
    (the means, 1.125 ms apart, are checked at the analytical level: here a vehicle's wait is constant
    between reselections, too few independent draws to resolve 1 ms)."""
    out = {}
    for scs, s in ((15, 4), (60, 1)):
        r = highway(SidelinkNrMode2(density=0.1, scs_khz=scs, subchannels=s), duration=2.0)
        hist, slot = r["latency_slots"], r["slot"]
        lat = np.flatnonzero(hist) * slot
        out[scs] = (lat.min(), lat.max())
    assert out[15][0] == pytest.approx(2e-3, abs=1e-9) and out[15][1] <= 101e-3 + 1e-9
    assert out[60][0] < 1e-3 and out[60][1] <= 100.25e-3 + 1e-9  # sooner than any beacon at 15 kHz


def test_analytical_level_latency_drops_with_the_slot():
    """(C-3): L = (k + 1) slot, k ~ U{1..P}: mean RRI / 2 + 1.5 slot (51.5 ms at 15 kHz, 50.375 ms at 60 kHz),
    from 2 slots to P + 1; in the platoon loop the histogram stays within that (at 60 kHz below 15 kHz's 2 ms
    floor)."""
    from platoonlab.network.cv2x.analytical import access_latency

    means = {}
    for scs in (15, 60):
        radio = SidelinkNrMode2(scs_khz=scs, subchannels=1)
        u = (np.arange(radio.rri_slots * 100) + 0.5) / (radio.rri_slots * 100)  # each k equally often
        means[scs] = access_latency(radio, u).mean()
        assert means[scs] == pytest.approx(0.05 + 1.5e-3 * 15 / scs, rel=1e-12)
        data = scenario(**{"simulation": {"dt": 0.01, "duration": 30.0},
                           "network": {"type": "beacon", "period": 0.1,
                                       "channel": {"type": "cv2x", "mode": "nr-mode2", "scs_khz": scs,
                                                   "subchannels": 1}}})
        hist = run(data).radio.latency_hist.sum(axis=0)
        seen = np.flatnonzero(hist) * 1e-6  # [s] (1 us bins)
        slot = 1e-3 * 15 / scs
        assert seen.min() >= 2 * slot - 2e-6 and seen.max() <= 0.1 + slot + 2e-6
        assert seen.max() > 0.09 and seen.min() < (2.5e-3 if scs == 15 else 1.5e-3)
    assert means[15] - means[60] == pytest.approx(1.125e-3, rel=1e-9)


@pytest.mark.slow
def test_event_nr_at_lte_numerology_delivers_as_lte():
    """15 kHz, 4 sub-channels and LTE's BLER curve: LTE's slot, resources and noise; only the pick differs (LTE: the 20 % lowest
    S-RSSI; NR: any left). 200 veh/km at 20 Hz (the loaded case), 2 runs x 6 s: the PDR within 1 point in
    the mean over 0-500 m and 2 at every bin (measured 0.1 and 0.3; at 100 veh/km, 10 Hz the ranking
    matters more: 1.3 and 2.6, docs/network.md)."""
    lte = error_rates(highway_experiment(SidelinkMode4(density=0.2, rri=0.05), runs=2, duration=6.0, seed=11))
    nr = error_rates(highway_experiment(NrOnLteCurve(density=0.2, rri=0.05, scs_khz=15, subchannels=4),
                                        runs=2, duration=6.0, seed=11))
    deviation = 100 * np.abs(lte["pdr"] - nr["pdr"])
    assert deviation.mean() <= 1.0 and deviation.max() <= 2.0, deviation.round(2)
    np.testing.assert_allclose(nr["hd"], lte["hd"], atol=0.004)


@pytest.mark.slow
@pytest.mark.parametrize("beta, lam", [(0.2, 10), (0.1, 20)])
def test_event_level_matches_the_model(beta, lam):
    """30 kHz, 2 sub-channels of 10 PRBs (10 MHz): PDR(d) and each error within 3 points in the mean over
    0-500 m (GM eq. 35's measure), HD, SEN, PRO within 3 at every bin, COL and PDR within 6 (measured with
    NR's LDPC curve, 2 runs x 8 s, benchmarks/nr.py: COL 1.84 / 3.39 and 1.24 / 2.65 mean / max, PDR
    1.95 / 3.53 and 1.47 / 3.18; docs/network.md)."""
    radio = SidelinkNrMode2(density=beta, rri=1.0 / lam)
    result = highway_experiment(radio, runs=2, duration=6.0, seed=11)
    measured, model = error_rates(result), errors(radio, result["distance"])
    for name in ("hd", "sen", "pro", "col", "pdr"):
        deviation = 100 * np.abs(measured[name] - getattr(model, name))
        assert deviation.mean() <= 3.0, (name, deviation.round(2))
        assert deviation.max() <= (6.0 if name in ("col", "pdr") else 3.0), (name, deviation.round(2))
    assert measured["col"].max() > 0.05


# ------------------------------------------------------------------- schema, engines, command line
def nr_channel(**channel) -> dict:
    return scenario(**{"runs": 2, "simulation.duration": 20.0,
                       "network": {"type": "beacon", "period": 0.1,
                                   "channel": {"type": "cv2x", "mode": "nr-mode2", **channel}}})


@pytest.mark.parametrize("channel, field, says", [
    ({"scs_khz": 45}, "scs_khz", "Input should be 15, 30 or 60"),
    ({"subchannels": 3}, "subchannels", "3 sub-channels of 10 PRBs need 30 PRBs; 10 MHz at 30 kHz has 24"),
    ({"subchannel_prbs": 12, "scs_khz": 60}, "subchannel_prbs", "no sub-channel of 12 PRBs fits"),
    ({"t1": 6}, "t1", "T_proc,1 = 5 slots"),
    ({"t2": 0.2}, "t2", "within the reservation period"),
    ({"t2": 0.001, "scs_khz": 15}, "t2", "must end after T1"),
    ({"candidate_share": 0.3}, "candidate_share", "Input should be"),
    ({"bandwidth_mhz": 15}, "bandwidth_mhz", "Input should be")])
def test_bad_nr_fields_are_named(channel, field, says):
    with pytest.raises(InputError, match=f"test.toml: network.channel.{field}: .*{says}"):
        model_of(nr_channel(**channel))


def test_a_window_of_its_own_slot_only_is_refused():
    """A 1 ms period at 15 kHz: the window [n + 1, n + 1] is the slot n + P, the station's own, unmonitored."""
    data = nr_channel(scs_khz=15)
    data["simulation"] = {"dt": 0.001, "duration": 1.0}
    data["network"]["period"] = 0.001
    with pytest.raises(InputError, match="network.channel.t2: the window .* holds 0 monitored resources"):
        model_of(data)


def test_nr_fields_are_refused_in_lte_mode():
    data = nr_channel(scs_khz=30)
    data["network"]["channel"]["mode"] = "lte-mode4"
    with pytest.raises(InputError, match='network.channel.scs_khz: only for mode = "nr-mode2"'):
        model_of(data)


def test_nr_reservation_periods_and_slots():
    data = nr_channel()
    data["network"]["period"] = 0.03  # 30 ms: an NR period, no LTE one
    assert model_of(data).network.radio.rri == pytest.approx(0.03)
    data["network"]["period"] = 0.15
    with pytest.raises(InputError, match="network.period: 0.15 s is no NR-V2X reservation period"):
        model_of(data)
    data = nr_channel(level="event", scs_khz=60)
    data["simulation"] = {"dt": 0.00125, "duration": 1.0}  # 5 slots of 0.25 ms: allowed
    data["network"]["period"] = 0.1
    assert model_of(data).network.radio.slot == 0.25e-3
    data["simulation"]["dt"] = 0.0001
    data["network"]["period"] = 0.1
    with pytest.raises(InputError, match="simulation.dt: 0.0001 s is not a whole number of 0.25 ms slots"):
        model_of(data)


def test_bad_nr_on_the_command_line_exits_2(tmp_path: Path):
    result = CliRunner().invoke(app, ["run", "cacc-sinusoid-lte-mode4", "--out", str(tmp_path / "r"),
                                      "--set", "network.channel.mode=nr-mode2", "--set",
                                      "network.channel.subchannels=4"])
    assert result.exit_code == 2 and "network.channel.subchannels" in result.output
    assert not (tmp_path / "r").exists()


def test_engines_agree_on_nr_beacons():
    data = scenario(**{"runs": 3, "simulation.duration": 30.0,
                       "spacing": {"type": "constant-distance", "distance": 150.0},
                       "network": {"type": "beacon", "period": 0.1,
                                   "channel": {"type": "cv2x", "mode": "nr-mode2", "density": 200.0}}})
    fast, reference = both_engines(model_of(data), run_keys(3, 3))
    assert_engines_agree(fast, reference)
    for name in ("sent", "delivered", "distance_sum", "latency_hist"):
        np.testing.assert_array_equal(getattr(fast.radio, name), getattr(reference.radio, name))
    pdr = fast.radio.delivered / fast.radio.sent
    assert pdr.min() < 0.85 < pdr.max()
    # the per-run metric pdr (campaigns): each run sends as many beacons, so its mean is the pooled ratio
    np.testing.assert_array_equal(fast.radio.run_pdr, reference.radio.run_pdr)
    assert fast.radio.run_pdr.shape == (3,) and np.unique(fast.radio.run_pdr).size == 3
    assert fast.radio.run_pdr.mean() == pytest.approx(fast.radio.delivered.sum() / fast.radio.sent.sum(), rel=1e-12)


def test_nr_event_level_in_the_platoon_accounts_for_every_beacon():
    data = scenario(**{"runs": 1, "simulation": {"dt": 0.01, "duration": 3.0},
                       "spacing": {"type": "constant-distance", "distance": 150.0},
                       "network": {"type": "beacon", "period": 0.1,
                                   "channel": {"type": "cv2x", "mode": "nr-mode2", "level": "event",
                                               "scs_khz": 60}}})
    s = run(data).radio
    np.testing.assert_array_equal(s.sent - s.delivered, s.errors.sum(axis=1))
    assert (s.delivered > 0).all()
    for lat in s.latency_samples:  # 2..400 slots of 0.25 ms, plus the slot
        assert lat.size and lat.min() >= 0.25e-3 - 1e-12 and lat.max() <= 0.1 + 0.5e-3 + 1e-12


def test_an_nr_run_folder(tmp_path: Path):
    import json

    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "lpf-trapezoid-nr-mode2", "--out", str(out), "--no-report", "--set",
                                      "simulation.duration=10"])
    assert result.exit_code == 0, result.output
    network = json.loads((out / "metrics.json").read_text())["network"]
    assert network["channel"] == "cv2x" and network["mode"] == "nr-mode2"
    assert network["busy_ratio"] == pytest.approx(errors(SidelinkNrMode2(density=0.1), [0.0]).cbr)
    for link in network["links"]:  # (C-3) at 0.5 ms slots: 1 .. 100.5 ms
        assert 0.001 - 1e-6 <= link["latency_p50"] <= link["latency_p99"] <= 0.1005 + 1e-6
        assert sum(link["errors"].values()) == pytest.approx(link["beacons"] * (1 - link["pdr"]), abs=1e-9)
