"""The predictive detector (issue 14, item 2): silent through the seed's manoeuvre and
losses, quick on every attack that changes what the controller reads; Algorithm 1 as
printed false-alarms on the same manoeuvre (a regression guard of the issue's observation).
The 100-seed figures are in benchmarks/README.md ("Detection under the manoeuvre")."""

import numpy as np
import pytest
from scipy.linalg import expm

from platoonlab.analysis.metrics import compute_metrics
from platoonlab.control.predictive_kernels import Predictive, gap_terms, innovation
from platoonlab.platoon.run import execute
from platoonlab.scenario.load import load

# The seed's trapezoid (1 m/s^2, 20 -> 30 -> 20 m/s) compressed in time: accelerating over
# 2-12 s, braking over 22-32 s; attacks from 27 s, mid-braking; 10 % loss, 10-50 ms.
MANOEUVRE = ['leader={type="trapezoid",v_initial=20.0,v_cruise=30.0,v_final=20.0,accel=1.0,decel=1.0,'
             't_start=2.0,cruise_time=10.0}', "simulation.duration=36"]
RUNS = 10


def detection(name, detector, *sets, runs=RUNS):
    loaded = load(name, [f"runs={runs}", *MANOEUVRE, f"controller.detector={detector}", *sets])
    out = execute(loaded)
    return out.result, compute_metrics(out.result, 0.1)


def test_the_prediction_is_the_lag_models_exact_flow_for_a_held_command():
    # x = (r, v, a), a' = (u - a) / T: the flow of the augmented system (x, u) by expm. A
    # beacon on that flow, declaring the same command, has a zero innovation in the kernel.
    T, h, u = 0.7, 0.37, 1.3
    x0 = np.array([12.0, 21.0, -0.4])
    A = np.zeros((4, 4))
    A[0, 1] = A[1, 2] = 1.0
    A[2, 2], A[2, 3] = -1.0 / T, 1.0 / T
    exact = (expm(A * h) @ np.append(x0, u))[:3]
    decay, g1, g2, g3 = gap_terms(h, T)
    assert np.isclose(decay, np.exp(-h / T), rtol=0, atol=1e-15)
    p = Predictive(*(np.zeros(0),) * 3, np.zeros(0), np.array([0.1, 0.05, 0.1]), 0.8, 3.5, 0.5, 2.0, 0.005)
    for f in range(3):
        nu, centre, bound = innovation(np.append(exact, u), np.append(x0, u), h, T, p, f)
        assert abs(nu) < 1e-12 and centre == 0.0
        assert bound == pytest.approx((0.8 + 3.5 * h) * (g3, g2, g1)[f] + p.tolerance[f], rel=1e-15)


@pytest.mark.parametrize("topology", ["lpf", "br"])
def test_no_false_alarm_through_the_manoeuvre_and_the_seed_detector_does_false_alarm(topology):
    res, m = detection(f"resilient-nominal-{topology}", "predictive")
    assert res.engine == "compiled"  # the detector's kernel runs in the compiled tick (docs/engine.md)
    det = m["detection"]
    assert det["detector"] == "predictive"
    assert det["false_positives"] == 0 and det["false_alarm_runs"] == 0
    if topology == "lpf":  # Algorithm 1 as printed on the same runs: every run false-alarms
        _, seed = detection("resilient-nominal-lpf", "seed")
        assert seed["detection"]["false_alarm_runs"] == RUNS


def test_no_false_alarm_under_bursts_of_losses():
    res, m = detection("resilient-burst-lpf", "predictive", runs=6)
    assert np.asarray(res.age).max() > 0.5  # the bursts did starve the links
    assert m["detection"]["false_positives"] == 0 and m["overall"]["collisions"] == 0
    assert m["detection"]["attacks"][0]["effect"] == "availability"


@pytest.mark.parametrize("attack", [
    ("resilient-spoofing-v3-br", "attacks.0.start=27.0"),
    ("resilient-falsification-v4-lpf", "attacks.0.start=27.0"),
    ("resilient-nominal-lpf", 'attacks=[{type="replay",targets=[3],start=27.0,lag=1.0}]'),
], ids=["spoofing-v3-br", "falsification-v4-lpf", "replay-v3-lpf"])
def test_attacks_during_the_manoeuvre_are_detected_within_a_second(attack):
    name, change = attack
    _, m = detection(name, "predictive", change, runs=6)
    det = m["detection"]
    (a,) = det["attacks"]
    assert a["effect"] in ("content", "motion")
    assert a["detection"]["detected"] == a["detection"]["of"] > 0  # every attacked link, every run
    assert a["detection"]["time_to_detect_max"] < 1.0
    assert det["false_positives"] == 0 and m["overall"]["collisions"] == 0


def test_a_lie_that_stops_is_readmitted_after_the_hysteresis_and_one_that_persists_is_not():
    res, _ = detection("resilient-falsification-v4-lpf", "predictive", "attacks.0.start=27.0",
                       "attacks.0.stop=30.0", "controller.predictive.readmit_after=1.0", runs=1)
    e = res.model.links.index(5, 4)
    flagged, t = res.link_records["flagged"][:, 0, e] > 0.5, res.time
    assert flagged[(t > 27.3) & (t < 30.0)].all() and not flagged[t > 31.5].any()
    res, _ = detection("resilient-falsification-v4-lpf", "predictive", "attacks.0.start=27.0", runs=1)
    assert (res.link_records["flagged"][:, 0, e][t > 27.3] > 0.5).all()


def test_algorithm_1_settings_are_refused_with_the_predictive_detector():
    from platoonlab.core.errors import InputError

    with pytest.raises(InputError, match="sequential"):
        load("resilient-nominal-lpf", ["controller.detector=predictive", "controller.sequential=true"])
    with pytest.raises(InputError, match="predictive"):
        load("resilient-nominal-lpf", ["controller.predictive.readmit_after=3.0"])
    # A resolved scenario.toml writes every default: those load (certify and re-runs read it).
    load("resilient-manoeuvre-nominal-lpf", ["controller.sequential=false", "controller.readmit_after=1.0"])
    load("resilient-nominal-lpf", ["controller.predictive.readmit_after=2.0"])
