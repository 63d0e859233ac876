"""The compiled tick and the numpy loop agree on generated scenarios: every controller,
topology, network, loss model, attack, integrator, disturbance and radar noise mixed."""

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from tests.engine.agreement import assert_engines_agree, both_engines
from tests.helpers import model_of

PLEXE = ("acc", "cacc", "ploeg", "flatbed", "consensus")


def controller(draw, kind):
    if kind in ("adaptive-sync", "linear-consensus"):
        zeta = [0.0, 0.0, 0.0] if kind == "linear-consensus" else [draw(st.floats(0.0, 0.05)) for _ in range(3)]
        return {"type": kind, "gains": [draw(st.floats(0.2, 2.0)), draw(st.floats(0.5, 4.0)),
                                        draw(st.floats(0.1, 2.0))], "zeta": zeta}
    if kind == "resilient-consensus":
        spec = {"type": kind, "b": draw(st.floats(1.0, 4.0)), "k": draw(st.floats(0.5, 3.0)),
                "delta": draw(st.floats(0.05, 1.0)), "mitigation": draw(st.booleans())}
        if draw(st.booleans()):  # the predictive detector, its bounds from tight (flags) to loose
            spec["detector"] = "predictive"
            spec["predictive"] = {"command_change": draw(st.floats(0.0, 1.0)), "command_rate": draw(st.floats(0.0, 4.0)),
                                  "position_tolerance": draw(st.floats(0.01, 0.2)),
                                  "readmit_score": draw(st.floats(0.1, 0.9)), "readmit_after": draw(st.floats(0.1, 1.0))}
            return spec
        spec["sequential"] = draw(st.booleans())
        if draw(st.booleans()):
            spec.update(readmit_below=draw(st.floats(0.05, 0.5)), readmit_after=draw(st.floats(0.1, 1.0)))
        return spec
    spec = {"type": kind}
    if draw(st.booleans()):
        spec["fallback"] = {"kind": draw(st.sampled_from(["acc", "hold"])), "max_age": draw(st.floats(0.05, 0.4))}
    if draw(st.booleans()):
        spec["use_controller_acceleration"] = draw(st.sampled_from([0.0, 1.0]))
    return spec


def network(draw, dt):
    if draw(st.booleans()):
        law = draw(st.sampled_from(["constant", "sinusoid", "sawtooth", "random-walk"]))
        delay = {"constant": {"type": "constant", "value": draw(st.sampled_from([0.0, 0.05, 0.033]))},
                 "sinusoid": {"type": "sinusoid", "mean": 0.1, "amplitude": 0.05, "omega": 3.0},
                 "sawtooth": {"type": "sawtooth", "low": 0.01, "high": 0.12},
                 "random-walk": {"type": "random-walk", "initial": 0.05, "step": 0.01, "bound": 0.2}}[law]
        return {"type": "prescribed", "delay": delay}
    loss = draw(st.sampled_from([
        {"type": "none"}, {"type": "bernoulli", "p": 0.2},
        {"type": "gilbert-elliott", "p": 0.1, "r": 0.3, "loss_good": 0.05, "loss_bad": 0.9}]))
    latency = draw(st.sampled_from([{"type": "constant", "value": 0.0}, {"type": "constant", "value": 0.045},
                                    {"type": "uniform", "low": 0.0, "high": 0.15}]))
    period = dt * draw(st.integers(1, 12))
    return {"type": "beacon", "period": period, "phase": draw(st.sampled_from(["aligned", "staggered"])),
            "latency": latency, "loss": loss}


def attack(draw, n):
    kind = draw(st.sampled_from(["falsification", "replay", "spoofing", "dos", "burst", "delay-injection"]))
    spec = {"type": kind, "start": draw(st.floats(0.0, 2.0))}
    if draw(st.booleans()):
        spec.update(period=1.0, duration=0.4)
    targets = draw(st.lists(st.integers(1, n - 1), min_size=1, max_size=2, unique=True))
    if kind == "falsification":
        spec.update(targets=targets, field=draw(st.sampled_from(["position", "speed", "acceleration", "control"])),
                    offset=draw(st.floats(-3.0, 3.0)), ramp=draw(st.floats(-0.5, 0.5)),
                    noise_std=draw(st.sampled_from([0.0, 0.3])))
    elif kind == "replay":
        spec.update(targets=targets, lag=draw(st.sampled_from([0.05, 0.3])))
    elif kind == "spoofing":
        spec.update(targets=targets, offset=draw(st.floats(-2.0, 2.0)))
    elif kind == "dos":
        spec.update(targets=targets, delivery=draw(st.floats(0.0, 1.0)))
    elif kind == "burst":
        spec.update(low=0.2, high=0.7, hold=0.5)
    else:
        spec.update(targets=targets, extra=draw(st.sampled_from([0.02, 0.025, 0.1])))
    return spec


@st.composite
def scenarios(draw):
    n_followers = draw(st.integers(1, 5))
    n = n_followers + 1
    dt = draw(st.sampled_from([0.01, 0.02]))
    kind = draw(st.sampled_from(["adaptive-sync", "linear-consensus", "resilient-consensus", *PLEXE]))
    topology = draw(st.sampled_from(["lpf", "pf", "blf", "br", "custom"]))
    top = {"type": topology}
    if topology == "custom":
        rng = np.random.default_rng(draw(st.integers(0, 99)))
        matrix = np.where(rng.random((n, n)) < 0.5, rng.uniform(0.2, 1.5, (n, n)), 0.0)
        matrix[0] = 0.0
        np.fill_diagonal(matrix, 0.0)
        matrix[np.arange(1, n), np.arange(n - 1)] += 0.5  # the leader stays reachable
        top["matrix"] = matrix.tolist()
    data = {
        "schema_version": 1, "name": "generated", "seed": draw(st.integers(0, 2**31)), "runs": draw(st.integers(1, 3)),
        "simulation": {"dt": dt, "duration": draw(st.sampled_from([3.0, 6.0])),
                       "integrator": draw(st.sampled_from(["zoh", "zoh-linear", "euler", "plexe-euler", "plexe-ballistic"]))},
        "platoon": {"followers": n_followers, "lag": [draw(st.floats(0.2, 0.8)) for _ in range(n)], "length": 4.0,
                    "u_min": -8.0, "u_max": 2.5,
                    "initial": {"position_error": [draw(st.floats(-2.0, 2.0)) for _ in range(n_followers)]}},
        "leader": draw(st.sampled_from([
            {"type": "constant", "speed": 20.0},
            {"type": "sinusoid", "mean": 20.0, "amplitude": 3.0, "frequency": 0.3},
            {"type": "emergency-braking", "speed": 20.0, "t_brake": 1.0, "decel": 6.0}])),
        "topology": top,
        "network": network(draw, dt),
        "controller": controller(draw, kind),
        "attacks": [attack(draw, n) for _ in range(draw(st.integers(0, 3)))],
    }
    if draw(st.booleans()):
        data["simulation"]["record_period"] = 5 * dt
    if kind not in PLEXE:
        data["spacing"] = draw(st.sampled_from([{"type": "constant-distance", "distance": 5.0},
                                                {"type": "constant-headway", "standstill": 2.0, "headway": 0.6}]))
    if draw(st.booleans()):
        data["disturbances"] = [{"type": "sinusoid", "vehicles": [n - 1], "amplitude": 1.5, "omega": 2.0}]
    if kind in PLEXE and draw(st.booleans()):
        data["sensors"] = {"radar_gap_std": 0.2, "radar_speed_std": 0.1}
    return data


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=scenarios())
def test_engines_agree_on_generated_scenarios(data):
    try:
        model = model_of(data)
    except InputError:  # e.g. CACC on P-F (no leader link): refused for both engines alike
        assume(False)
    fast, reference = both_engines(model, run_keys(data["seed"], data["runs"]))
    assert_engines_agree(fast, reference)
