"""Detection metrics that mean what they say (issue 14, item 1): an attack is detected only
by a flag raised after its start on a link whose delivered information it changed in a way
the controller reads; every other flag is a false positive; an attack that changes nothing
the controller reads has no effect."""

import numpy as np

from platoonlab.analysis.detection import attack_effects
from platoonlab.analysis.metrics import compute_metrics
from platoonlab.platoon.run import execute
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import load

# The seed's manoeuvre (lpf-trapezoid's leader) behind the resilient platoon: Algorithm 1
# flags honest links 4<-3 ... 7<-6 while the platoon accelerates (12.9-14.5 s).
TRAPEZOID = ('leader={type="trapezoid",v_initial=20.0,v_cruise=30.0,v_final=20.0,accel=1.0,decel=1.0,'
             't_start=10.0,cruise_time=40.0}')
SHORT = ["runs=3", TRAPEZOID, "simulation.duration=30"]


def run(name, *sets):
    result = execute(load(name, [*SHORT, *sets])).result
    return result, compute_metrics(result, 0.1)["detection"]


def test_a_falsified_speed_the_law_never_reads_has_no_effect_and_its_flags_are_false_positives():
    lied, det = run("resilient-falsification-v4-lpf", "attacks.0.field=speed", "attacks.0.start=5.0")
    nominal, det0 = run("resilient-nominal-lpf")
    assert np.array_equal(lied.states, nominal.states)  # bit-identical trajectories
    (attack,) = det["attacks"]
    assert attack["effect"] == "none" and attack["detection"] == "n/a" and attack["links"] == []
    assert det["attacked_links"] == {}
    # The manoeuvre's flags are still there, all of them false positives (as without the attack).
    assert det["false_positives"] == det0["false_positives"] > 0
    assert det["false_alarm_runs"] == 3 and "5<-4" in det["false_positive_links"]


def test_a_flag_standing_since_before_the_attack_is_not_a_detection():
    # 5 <- 4 is flagged by the manoeuvre at ~14 s and, with mitigation, stays flagged; a
    # position lie of vehicle 4 from 20 s finds it flagged already: no flag is raised.
    _, det = run("resilient-falsification-v4-lpf", "attacks.0.start=20.0")
    (attack,) = det["attacks"]
    assert attack["effect"] == "content" and attack["links"] == ["5<-4"]
    assert attack["detection"]["detected"] == 0 and det["attacked_links"]["5<-4"]["detected_runs"] == 0
    assert "5<-4" in det["false_positive_links"]  # raised before the start


def test_a_lie_in_steady_formation_is_detected_by_the_flag_it_raises():
    result = execute(load("resilient-falsification-v4-lpf", ["runs=2", "simulation.duration=75"])).result
    det = compute_metrics(result, 0.1)["detection"]
    (attack,) = det["attacks"]
    assert attack["detection"]["detected"] == 2 and attack["detection"]["time_to_detect_max"] <= 0.2
    assert det["false_positives"] == 0


def _effects(name, *sets):
    loaded = load(name, list(sets))
    return attack_effects(build_model(loaded), loaded.scenario.simulation.duration)


def test_attacks_are_classified_by_what_the_controller_reads():
    fals = "resilient-falsification-v4-br"
    # Algorithm 1 and the law read positions everywhere and the speed of the leader only.
    assert _effects(fals, "attacks.0.field=acceleration")[0]["effect"] == "none"
    assert _effects(fals, "attacks.0.field=speed")[0]["effect"] == "none"
    assert _effects(fals, "attacks.0.offset=0.0")[0]["effect"] == "none"
    assert _effects(fals, "attacks.0.start=150.0")[0]["effect"] == "none"  # after the run
    (pos,) = _effects(fals)
    links = build_model(load(fals)).links
    assert pos["effect"] == "content"
    assert list(pos["links"]) == list(np.flatnonzero(links.sender == 4)) and len(pos["links"]) == 6
    # The predictive detector reads every field: a falsified speed changes what it reads.
    assert _effects(fals, "attacks.0.field=speed", "controller.detector=predictive")[0]["effect"] == "content"
    assert _effects("resilient-spoofing-v3-lpf")[0]["effect"] == "motion"
    assert _effects("resilient-spoofing-v3-lpf", "attacks.0.offset=0.0")[0]["effect"] == "none"
    assert _effects("resilient-dos-v3-lpf")[0]["effect"] == "availability"
    assert _effects("resilient-burst-lpf")[0]["effect"] == "availability"
