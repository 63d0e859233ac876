"""Collaborative detection (Algorithm 1) on the virtual platoon: the geometry of gamma, the
attacked built-ins, no false positives in the nominal built-ins, detection off unchanged,
the detection metrics, bad input."""

import hashlib
import json
import platform

import numpy as np
import pytest
from typer.testing import CliRunner

from platoonlab.attacks.payload import Falsification
from platoonlab.attacks.schedule import Schedule
from platoonlab.cli import app
from platoonlab.control.resilient import DetectionParams
from platoonlab.junction.crossing import CrossingResult, CrossingVehicle
from platoonlab.junction.detection import CrossingDetection, VirtualPlatoonDetection
from platoonlab.junction.geometry import Junction, Route
from platoonlab.junction.metrics import detection_metrics, occupancy
from platoonlab.junction.run import execute_junction
from platoonlab.network.topology import Links
from platoonlab.scenario.load import load

runner = CliRunner()
QUIET = ["animation=false", "baseline=false"]


def detector(n=3, delta=0.5, engage_after=0.0, dt=0.01):
    links = Links.from_adjacency(np.ones((n, n)) - np.eye(n))
    params = DetectionParams(delta, True, True, None, 1.0, dt)
    return links, VirtualPlatoonDetection(links, CrossingDetection(params, engage_after))


def test_gamma_is_zero_in_formation_with_delayed_beacons_and_a_lie_is_flagged():
    # Three members at their slots D = 0, 16, 33 m behind the virtual leader at x_L = -20 m,
    # moving at v* = 10 m/s; every beacon is 0.08 s old, so it shows the sender 0.8 m back.
    links, det = detector()
    D = np.array([[0.0, 16.0, 33.0]])
    x = -20.0 - D
    age = np.full((1, links.size), 0.08)
    beacon = x[:, links.sender] - 0.8
    member = np.ones((1, 3), bool)
    state = det.init(1)
    for k in range(3):  # engage_after = 0: engaged after the first calm step
        state = det.step(0.01 * k, x, beacon, age, member, D, np.array([-20.0]), 10.0, state)
    np.testing.assert_allclose(state.epsilon, 0.0, atol=1e-12)
    assert state.engaged.all() and not state.flagged.any()
    # Vehicle 1's beacons now claim 30 m further along. Observer 0 hears the leader (gamma 0),
    # vehicle 2 (0) and vehicle 1 (-30): belief -10, eps 20 for 1 and 10 for 2; 1 is the worst
    # and is flagged; the belief over the leader and 2 is 0 again, so 2 stays trusted and
    # 1's eps against that belief is 30.
    lie = beacon + 30.0 * (links.sender == 1)
    state = det.step(0.03, x, lie, age, member, D, np.array([-20.0]), 10.0, state)
    flagged = {f"{i}<-{j}" for i, j, f in zip(links.receiver, links.sender, state.flagged[0]) if f}
    assert flagged == {"0<-1", "2<-1"}
    np.testing.assert_allclose(state.epsilon[0, (links.sender == 1)], 30.0)
    np.testing.assert_allclose(state.epsilon[0, (links.sender != 1) & (links.receiver != 1)], 0.0, atol=1e-12)


def test_a_link_is_tested_only_after_engaging():
    # Member 1 joined 20 m ahead of its slot: its (true) claims are away from the belief, so
    # the link is not tested (no flag) and does not engage until they settle.
    links, det = detector(n=2, engage_after=0.05)
    D = np.array([[0.0, 16.0]])
    member = np.ones((1, 2), bool)
    age = np.zeros((1, links.size))
    state = det.init(1)
    x = np.array([[-20.0, -16.0]])  # vehicle 1 at -16 instead of -36
    for k in range(10):
        state = det.step(0.01 * k, x, x[:, links.sender], age, member, D, np.array([-20.0]), 10.0, state)
    e01 = np.flatnonzero((links.receiver == 0) & (links.sender == 1))[0]
    assert not state.flagged.any() and not state.engaged[0, e01]
    np.testing.assert_allclose(state.epsilon[0, e01], 20.0)  # its claimed distance to its slot
    x = np.array([[-20.0, -36.0]])  # at its slot: calm for 0.05 s (5 steps), then engaged
    for k in range(5):
        state = det.step(0.1 + 0.01 * k, x, x[:, links.sender], age, member, D, np.array([-20.0]), 10.0, state)
        assert state.engaged[0, e01] == (k == 4)


def test_falsification_builtins_detected_crosses_undetected_collides():
    on = execute_junction(load("junction-falsification-v1", QUIET))
    off = execute_junction(load("junction-falsification-v1-undetected", QUIET))
    assert [r["conflicts"] for r in on.metrics["per_run"]] == [0] * 5
    assert on.metrics["overall"]["min_crossing_gap"] > 0
    assert all(r["conflicts"] >= 1 and r["min_crossing_gap"] < 0 for r in off.metrics["per_run"])
    d = on.metrics["overall"]["detection"]
    assert d["false_positives"] == 0
    assert set(d["attacked_links"]) == {"0<-1", "2<-1"}  # the two observers of the liar
    for link in d["attacked_links"].values():
        assert link["detected_runs"] == link["exposed_runs"] == 5
        # The first lying beacon leaves within a beacon period (0.1 s) of the start and arrives
        # within 50 ms; one loss costs another period; flags are seen at the 0.05 s records.
        assert 0.0 <= link["time_to_detect_max"] <= 0.1 + 0.1 + 0.05 + 0.05


def test_run_folder_has_the_detection_metrics_plot_and_table(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", "junction-falsification-v1", "--set", "runs=1", "--set", "animation=false",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    d = json.loads((out / "metrics.json").read_text())["overall"]["detection"]
    assert d["delta"] == 0.5 and d["runs"] == 1 and d["attacked_links"]["2<-1"]["detected_runs"] == 1
    # The page draws eps_ij: the lying sender's links red, above delta once flagged, the threshold dashed.
    figures = json.loads((out / "plots" / "figures.json").read_text())["figures"]
    (figure,) = [f for f in figures if f["name"] == "detection"]
    lying = [tr for tr in figure["data"] if tr.get("legendgroup") == "lying"]
    assert lying and all(tr["line"]["color"] == "#d62728" for tr in lying)
    (flags,) = [tr for tr in figure["data"] if tr["name"] == "first flagged"]
    assert flags["y"] and min(flags["y"]) > 0.5
    assert [sh["y0"] for sh in figure["layout"]["shapes"] if sh["line"]["dash"] == "dash"] == [0.5]
    page = (out / "report.html").read_text()
    assert "<h2>Detection</h2>" in page and "delta = 0.5 m" in page and "2&lt;-1" in page
    assert 'id="fig-detection"' in page and not (out / "plots" / "detection.png").exists()
    assert runner.invoke(app, ["report", str(out), "--static"]).exit_code == 0
    assert (out / "plots" / "detection.png").is_file()  # the PNG when asked


def test_a_lie_told_before_the_platoon_engaged_is_never_trusted():
    lie_early = ["attacks.0.start=0.0"]
    on = execute_junction(load("junction-falsification-v1", QUIET + lie_early))
    off = execute_junction(load("junction-falsification-v1-undetected", QUIET + lie_early))
    assert on.metrics["overall"]["conflicts"] == 0 and off.metrics["overall"]["conflicts"] >= 1
    d = on.metrics["overall"]["detection"]
    assert d["false_positives"] == 0
    for link in d["attacked_links"].values():
        assert link["never_engaged_runs"] == link["exposed_runs"] == 5 and link["detected_runs"] == 0


def test_readmission_after_the_lie_stops():
    # The lie stops at 17 s; a flagged link whose eps stays below 0.3 m for 1 s is trusted again.
    out = execute_junction(load("junction-falsification-v1", QUIET + [
        "runs=1", "attacks.0.stop=17.0", "detection.readmit_below=0.3", "detection.readmit_after=1.0"]))
    res = out.results[0]
    liar_links = res.links.sender == 1
    flagged = res.flagged[:, 0][:, liar_links]
    on = res.time[flagged.any(axis=1)]
    assert 14.0 <= on.min() <= 14.3 and 18.0 <= on.max() <= 18.5  # 17 s + 1 s calm (+ a beacon)
    assert not flagged[-1].any() and out.metrics["overall"]["conflicts"] == 0


@pytest.mark.parametrize("name, overrides", [("junction-seed-5g", ["runs=5"]),
                                             ("junction-random", ["runs=3", "simulation.duration=70"])])
def test_no_false_positives_in_the_nominal_builtins(name, overrides):
    out = execute_junction(load(name, QUIET + overrides + ["detection={enabled=true}"]))
    overall = out.metrics["overall"]
    assert overall["conflicts"] == 0 and overall["detection"]["false_positives"] == 0
    # Not vacuous: the detection was armed on most links that shared the platoon for 10 s
    # (links shared briefly may not settle for engage_after = 2 s before one member crosses).
    for res in out.results:
        length = np.array([v.length for v in res.vehicles])
        inside = np.array([v.route.inside for v in res.vehicles])
        member = (res.rank[:, 0] >= 0) & (res.x[:, 0] - length <= inside)
        together = (member[:, res.links.receiver] & member[:, res.links.sender]).sum(axis=0) * np.diff(res.time)[0]
        engaged = res.engaged[:, 0].any(axis=0)
        assert engaged[together >= 10.0].mean() > 0.75
    if name == "junction-seed-5g":  # every link engaged before the first vehicle entered the CA
        for res in out.results:
            k = np.searchsorted(res.time, np.nanmin(occupancy(res)[0, :, 0]))
            assert res.engaged[k, 0].all()


# SHA-256 of (s, v, a, rank) of every run and baseline, computed with platoonlab at main
# cd58f1f (before the detection existed), same cases and digest as below. numpy's AVX-512
# kernels (its X86_V4 dispatch target) round some transcendental functions otherwise than
# its AVX2 and baseline ones, so the same code has other last bits there: one digest for
# each. "avx512": the hosts of 2026-12-14; "x86": an AMD EPYC (Zen 3, AVX2), 2026-12-23,
# where cd58f1f and main gave the same digests, with and without numpy's AVX2 kernels
# (NPY_DISABLE_CPU_FEATURES=X86_V3).
TODAY = {
    "seed-5g": ("junction-seed-5g", [],
                {"avx512": "01a073323320b99a8d6b10f35b39568c2b37bf14c3b5e53ca85ad4a725d3bfb9",
                 "x86": "20116d61f9fa74ed5bd40ce91d6195862419f5e20546671d18f66e5afaf04594"}),
    "seed-5g-falsified": ("junction-seed-5g", ["seed=7", "runs=2", 'attacks=[{type="falsification", targets=[1], '
                                                                   'start=12.0, offset=30.0}]'],
                          {"avx512": "f4e28a1c95da3ac2f18279179eb76e3aec13c4485f4d91a720c71a3537ab9079",
                           "x86": "77a74ecf459d01c347fdb430e5b591d1c454ef8f1ea4c1f3426717fef854ecc4"}),
    "seed-5g-noisy-lie-burst": ("junction-seed-5g", ['attacks=[{type="falsification", targets=[2], start=0.0, '
                                                     'offset=-20.0, noise_std=0.5}, {type="burst", start=2.0}]'],
                                {"avx512": "146f0154bc9d656096549b16a91aa77f06bd862767dce5eee17f616ab3dfa308",
                                 "x86": "8bf3f95f776f01e3b39c9e11597dc602e65e38f120f24bbb86d733496814e1ee"}),
    "seed-5g-replay": ("junction-seed-5g", ['attacks=[{type="replay", targets=[0], start=8.0, lag=1.0}]'],
                       {"avx512": "4093a149e668cae8088d9a00c4b69a3ca925da9be832d5b5cd31f88e7d5d1e21",
                        "x86": "5fe62d08f6f105b4aa25d8affa2cee0967db98663dac1ad38c6d7524f9fb1eec"}),
    "random": ("junction-random", ["runs=2", "simulation.duration=40"],
               {"avx512": "23638e775c3788806adce552f8548e80fe6d791a4c7830427a5503477740c893",
                "x86": "638f6cf5c16ca191031a4ac93a1365c014dc210d74d1a41c5e650ff2a3a48f0a"}),
}


def numpy_kernels() -> str | None:
    """Which digests of TODAY this machine's numpy reproduces: "avx512" where it runs its
    X86_V4 kernels, "x86" on other x86 CPUs, None elsewhere (no digest recorded)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_features__

    if platform.machine().lower() not in ("x86_64", "amd64"):
        return None
    # X86_V4 in numpy 2 (AVX512F/CD/VL/BW/DQ); numpy 1.x names the same set AVX512_SKX
    return "avx512" if __cpu_features__.get("X86_V4") or __cpu_features__.get("AVX512_SKX") else "x86"


def trajectory_digest(output) -> str:
    h = hashlib.sha256()
    for res in list(output.results) + [b for b in output.baselines if b is not None]:
        for arr in (res.s, res.v, res.a, res.rank):
            h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("case", sorted(TODAY))
@pytest.mark.parametrize("table", [[], ["detection={enabled=false, delta=0.1, engage_after=0.0}"]])
def test_detection_off_leaves_todays_trajectories_bit_identical(case, table):
    name, overrides, expected = TODAY[case]
    out = execute_junction(load(name, ["animation=false"] + overrides + table))
    kernels = numpy_kernels()
    if kernels is None:  # no digest of cd58f1f here: detection off equals no detection table
        reference = trajectory_digest(execute_junction(load(name, ["animation=false"] + overrides)))
    else:
        reference = expected[kernels]
    assert trajectory_digest(out) == reference
    assert out.results[0].flagged is None and "detection" not in out.metrics["overall"]


def synthetic_result(flagged: np.ndarray, start: float) -> CrossingResult:
    """Two vehicles, a hand-made flag record (R, 1, 2) on the links 0<-1, 1<-0."""
    j = Junction()
    vehicles = [CrossingVehicle(Route(j, "S", "straight"), 2000, 5.0, -6, 3, 14, 10.0),
                CrossingVehicle(Route(j, "W", "straight"), 2000, 5.0, -6, 3, 14, 10.0)]
    R = flagged.shape[0]
    time = 0.1 * np.arange(R)
    s = np.full((R, 1, 2), 100.0)  # far from the CA: members throughout
    rank = np.tile(np.array([0, 1]), (R, 1, 1))
    links = Links.from_adjacency(np.ones((2, 2)) - np.eye(2))
    attack = Falsification((1,), Schedule(start=start), offset=30.0)
    det = CrossingDetection(DetectionParams(0.5, True, True, None, 1.0, 0.01), 2.0)
    return CrossingResult(time, s, np.zeros_like(s), np.zeros_like(s), rank, vehicles, j, True, links, [attack],
                          det, np.zeros(flagged.shape), flagged, np.ones(flagged.shape, bool))


def test_detection_metrics_on_a_hand_made_record():
    links = Links.from_adjacency(np.ones((2, 2)) - np.eye(2))
    lie, honest = [int(np.flatnonzero(links.sender == s)[0]) for s in (1, 0)]  # 0<-1 lies, 1<-0 honest
    flagged = np.zeros((20, 1, 2), bool)
    flagged[13:, 0, lie] = True  # first flagged at t = 1.3 s; the lie starts at 1.0 s
    m = detection_metrics(synthetic_result(flagged, start=1.0))
    assert m["false_positives"] == 0 and m["false_alarm_runs"] == 0
    row = m["attacked_links"]["0<-1"]
    assert row["detected_runs"] == row["exposed_runs"] == 1 and row["never_engaged_runs"] == 0
    assert row["time_to_detect_max"] == pytest.approx(0.3)
    # A flag before the lie starts, and one on the honest link: two false positives.
    flagged[5:, 0, lie] = True
    flagged[8:, 0, honest] = True
    m = detection_metrics(synthetic_result(flagged, start=1.0))
    assert m["false_positives"] == 2 and m["false_alarm_runs"] == 1
    assert m["false_positive_links"] == ["0<-1", "1<-0"]


def test_bad_detection_input_names_the_field():
    bad = runner.invoke(app, ["validate", "junction-seed-5g", "--set", "detection={delta=-1.0}"])
    assert bad.exit_code == 2 and "detection.delta" in bad.output
    bad = runner.invoke(app, ["validate", "junction-seed-5g", "--set", "detection={threshold=1.0}"])
    assert bad.exit_code == 2 and "detection.threshold" in bad.output
    bad = runner.invoke(app, ["validate", "junction-seed-uncoordinated", "--set", "detection={enabled=true}"])
    assert bad.exit_code == 2 and "detection" in bad.output and "virtual-platoon" in bad.output
    assert len(bad.output.strip().splitlines()) == 1
