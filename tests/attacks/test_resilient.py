"""The resilient controller and Algorithm 1 on the seed's attack scenarios."""

import numpy as np
import pytest

from platoonlab.analysis.metrics import compute_metrics
from platoonlab.platoon.run import execute
from platoonlab.scenario.load import load


def outcome(name, *sets):
    out = execute(load(name, list(sets)))
    return out.result, compute_metrics(out.result, 0.1)


def test_falsification_is_detected_at_once_and_isolated():
    res, m = outcome("resilient-falsification-v4-lpf", "runs=3")
    det = m["detection"]
    link = det["attacked_links"]["5<-4"]
    assert link["detected_runs"] == 3 and link["time_to_detect_max"] <= 0.2  # the first lying beacon
    assert det["false_positives"] == 0
    assert m["overall"]["collisions"] == 0
    # Isolated: vehicle 5 keeps its gap (it follows the leader alone), unlike without mitigation.
    e5 = np.abs(res.spacing_error[res.time > 70, :, 4]).max()
    _, off = outcome("resilient-falsification-v4-lpf-unmitigated", "runs=3")
    res_off = execute(load("resilient-falsification-v4-lpf-unmitigated", ["runs=3"])).result
    e5_off = np.abs(res_off.spacing_error[res_off.time > 70, :, 4]).max()
    assert e5 < 0.1 < 2.0 < e5_off  # 5 m lie: vehicle 5 drifts 2.5 m when it believes it


def test_spoofing_is_detected_by_the_follower_and_nobody_collides():
    res, m = outcome("resilient-spoofing-v3-lpf", "runs=3")
    link = m["detection"]["attacked_links"]["4<-3"]
    assert link["detected_runs"] == 3
    # Measured 1.4-1.5 s: vehicle 3 must drift 2 delta = 1 m from where vehicle 4 believes
    # the formation puts it (see the closing note; the seed's 1 s target is not met here).
    assert 1.0 < link["time_to_detect_mean"] < 2.0
    assert m["overall"]["collisions"] == 0 and m["overall"]["min_gap"] > 2.5
    assert m["detection"]["false_positives"] == 0


@pytest.mark.parametrize("topology", ["lpf", "br"])
def test_the_nominal_scenario_gives_no_false_alarm(topology):
    _, m = outcome(f"resilient-nominal-{topology}", "runs=20", "simulation.record_period=0.1")
    assert m["detection"]["false_positives"] == 0 and m["detection"]["false_alarm_runs"] == 0


def test_one_liar_in_broadcast_makes_the_seeds_single_pass_flag_honest_neighbours():
    # With 7 neighbours a 5 m lie shifts the belief by 5/7 m > delta: in the same pass every
    # honest neighbour is flagged too. Flagging the worst first (sequential) does not.
    _, seed = outcome("resilient-falsification-v4-br", "runs=2")
    _, seq = outcome("resilient-falsification-v4-br", "runs=2", "controller.sequential=true")
    assert seed["detection"]["false_positives"] > 20
    assert seq["detection"]["false_positives"] == 0
    assert all(v["detected_runs"] == 2 for v in seq["detection"]["attacked_links"].values())


def test_channel_attacks_raise_no_alarm_and_cause_no_collision():
    for name in ("resilient-dos-v3-lpf", "resilient-burst-lpf"):
        res, m = outcome(name)
        assert m["detection"]["false_positives"] == 0
        assert m["overall"]["collisions"] == 0
        assert np.asarray(res.age).max() > 0.3  # the attack did starve the links


def test_roc_of_an_unmitigated_falsification():
    _, m = outcome("resilient-falsification-v4-lpf-unmitigated", "runs=2")
    roc = m["detection"]["roc"]
    delta = np.array(roc["delta"])
    tpr, fpr = np.array(roc["detection_rate"]), np.array(roc["false_alarm_rate"])
    assert tpr[np.isclose(delta, 0.5)][0] == 1.0 and tpr[np.isclose(delta, 5.0)][0] == 0.0
    assert np.all(np.diff(tpr) <= 0) and np.all(np.diff(fpr) <= 0)  # both fall as delta grows


def test_readmission_with_hysteresis_trusts_a_vehicle_again_after_the_attack():
    res, m = outcome("resilient-falsification-v4-lpf", "attacks.0.stop=80.0", "controller.readmit_below=0.2",
                     "controller.readmit_after=2.0")
    flagged = res.link_records["flagged"][:, 0, res.model.links.index(5, 4)]
    t = res.time
    assert flagged[(t > 71) & (t < 80)].all() and not flagged[t > 85].any()


def test_the_report_shows_detection_the_detected_set_and_the_roc(tmp_path):
    from platoonlab.run.pipeline import run_scenario

    folder, _ = run_scenario(load("resilient-falsification-v4-lpf", ["simulation.duration=75"]), tmp_path / "run")
    html = (folder / "report.html").read_text()
    assert "<h2>Detection</h2>" in html and "5&lt;-4" in html
    for plot in ("detection", "spacing_errors", "roc"):  # drawn by the page (Plotly), or PNGs without it
        from platoonlab.report.interactive import plotly_available

        assert f'id="fig-{plot}"' in html if plotly_available() else (folder / "plots" / f"{plot}.png").is_file()
