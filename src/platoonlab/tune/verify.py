"""Independent checks of a tuned point (docs/tune.md, "What is guaranteed").

- string stability at the nominal delay, decided without a grid (exact.string_check), and
  the string margin tau_c by bisection on that decision, confirmed at 8 delays in [0, tau_c];
- consensus family: the exact margin again by analysis/exact_margin.py (the platoon's
  closed loop, modal form or crossing search: another code path than the cascade's (3)), and
  the sound LMI bound of the constant-delay class (the reference Jensen LMI, as
  ``platoonlab certify`` computes it);
- the engine: every link delayed 0.95 and 1.05 x the exact margin (must converge, then
  diverge; analysis/delay_margin.converges, the linear loop, saturation lifted), or, when no
  delay destabilizes the loop, at the search's cap (must converge);
- u-max: the scenario's own run (its leader profile and network) with the tuned gains: the
  followers' commands must stay within [u_min, u_max].
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..scenario.load import LoadedScenario, set_key, validate
from ..analysis.cascade import string_check, string_margin

NEAR = {"displacement": 1e-9, "growth_limit": 1e15}  # as run/certify.py: room for a cascade's transient


def with_values(loaded: LoadedScenario, values: dict[str, float]) -> LoadedScenario:
    """The scenario with the parameters set (validated by the schema again)."""
    data = copy.deepcopy(loaded.scenario.model_dump(mode="json", exclude_none=True))
    for key, value in values.items():
        set_key(data, key, float(value), key)
    return LoadedScenario(validate(data, loaded.source), loaded.source, loaded.base_dir)


def exact_string(problem, values: dict) -> dict:
    form = problem.family.form(values)
    at_nominal = string_check(form, problem.tau_nominal)
    out = {"at_nominal": at_nominal}
    margin = problem.measure(values)["margin"]
    top = min(margin, problem.cap)
    tau_c = string_margin(form, high=top * (1 - 1e-6), resolution=1e-3, fast=False)
    probes = [float(t) for t in np.linspace(0.0, tau_c, 8)]
    verdicts = [string_check(form, t)["verdict"] for t in probes]
    out["string_margin"] = {"value": tau_c, "probes": probes, "verdicts": verdicts,
                            "confirmed": all(v == "stable" for v in verdicts)}
    return out


def consensus_cross_check(model, values: dict) -> dict:
    """The exact margin by analysis/exact_margin.py and the sound LMI bound (constant delays)."""
    from ..analysis.certificates import largest_certified_delay, largest_modal_certified_delay, reference_stability
    from ..analysis.closed_loop import consensus_closed_loop
    from ..analysis.exact_margin import exact_delay_margin
    from ..analysis.modal import shared_modal_form

    gains = np.array([values[f"controller.gains.{k}"] for k in range(3)])
    loop = consensus_closed_loop(model.links, model.vehicles.lag, gains, "single")
    exact = exact_delay_margin(loop)
    out = {"exact_margin": exact.value, "method": exact.method}
    if math.isfinite(exact.value) and exact.value > 0:
        top = min(2.0, 1.05 * exact.value)
        resolution = max(1e-3, min(0.005, 0.01 * top))
        forms = shared_modal_form([loop])
        if forms is not None:
            cert = largest_modal_certified_delay(forms, 0.0, top, resolution)
        else:
            cert = largest_certified_delay(reference_stability, [loop], 0.0, high=top, resolution=resolution)
        s = cert.summary()
        out["lmi"] = {k: s.get(k) for k in ("condition", "value", "sound", "accepted", "solver", "solve_time")}
    return out


def simulate_near_margin(loaded: LoadedScenario, problem, values: dict, margin: float, horizon: float) -> dict:
    """The engine just below and above the exact margin (linear loop, prescribed delay)."""
    from ..run.delay_margin import converges, fixed_gain_controller

    tuned = with_values(loaded, values)
    controller = None
    if problem.family.name == "consensus":
        from ..scenario.build import build_model

        gains = np.array([values[f"controller.gains.{k}"] for k in range(3)])
        links = build_model(tuned).links
        controller = fixed_gain_controller(links, np.tile(gains, (links.size, 1)))
    if not math.isfinite(margin):  # the linear loop, as certify checks it (run/certify_cascade.py)
        from ..run.certify_cascade import linear_variant

        standing = problem.family.form(values).age_dependent
        ok = converges(linear_variant(tuned, standing), problem.cap, "constant", horizon, controller, **NEAR)
        return {"at": problem.cap, "converges": ok, "agrees": ok, "horizon": horizon}
    below, above = 0.95 * margin, 1.05 * margin
    conv = converges(tuned, below, "constant", horizon, controller, **NEAR)
    div = not converges(tuned, above, "constant", horizon, controller, **NEAR)
    return {"below": below, "converges_below": conv, "above": above, "diverges_above": div,
            "agrees": bool(conv and div), "horizon": horizon}


def nominal_run(loaded: LoadedScenario, values: dict | None):
    """One run of the scenario (its leader, network, limits) with these values: (result, u-max check)."""
    from ..engine import simulate
    from ..core.rng import run_keys
    from ..scenario.build import build_model

    variant = with_values(loaded, values or {})
    data = variant.scenario.model_dump(mode="json", exclude_none=True)
    data["runs"] = 1
    variant = LoadedScenario(validate(data, loaded.source), loaded.source, loaded.base_dir)
    model = build_model(variant)
    result = simulate(model, run_keys(variant.scenario.seed, 1))
    u = result.control[:, 0, 1:]  # the applied command: saturated, so "within" means never at a limit
    lo, hi = model.vehicles.u_min[1:], model.vehicles.u_max[1:]
    check = {"u_peak": float(np.max(u)), "u_trough": float(np.min(u)), "u_max": float(np.min(hi)),
             "u_min": float(np.max(lo)), "within": bool(np.all(u < hi - 1e-9) and np.all(u > lo + 1e-9)),
             "spacing_error_max": float(np.max(np.abs(result.spacing_error[:, 0])))}
    return result, check
