"""`platoonlab tune`: search, verify, write tuned.toml, tune.json, the report and the campaign."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path

from ..core.errors import InputError
from ..core.jsonvalues import finite
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario, dump
from . import verify
from .families import choose, family_of
from .objectives import CONSTRAINTS, OBJECTIVES, LeaderProfile, Problem
from .search import front_of, optimize, pareto

CANDIDATES = 5  # u-max: candidates simulated, best first, before giving up


def nominal_delay(loaded: LoadedScenario) -> float:
    """The delay string stability is asked at: a prescribed constant delay, or a beacon's
    period plus its largest latency (the information age without losses)."""
    net = loaded.scenario.network
    kind = getattr(net, "type", None)
    if kind == "prescribed" and getattr(net.delay, "type", None) == "constant" and not net.links:
        return float(net.delay.value)
    if kind == "beacon":
        lat = net.latency
        top = {"constant": lambda: lat.value, "uniform": lambda: lat.high}.get(lat.type)
        if top is not None:
            return float(net.period + top())
    raise InputError("no nominal delay can be read from this network: give --tau", field="--tau",
                     source=loaded.source)


def check_options(objective: str, constraints: list[str], budget: float, tau: float | None, runs: int) -> None:
    if objective not in OBJECTIVES:
        raise InputError(f"must be one of {', '.join(OBJECTIVES)}", field="--objective")
    for c in constraints:
        if c not in CONSTRAINTS:
            raise InputError(f"{c!r} is not one of {', '.join(CONSTRAINTS)}", field="--constraint")
    if not (math.isfinite(budget) and budget > 0):
        raise InputError("must be a positive number of seconds", field="--budget")
    if tau is not None and not (math.isfinite(tau) and tau >= 0):
        raise InputError("must be a delay >= 0 [s]", field="--tau")
    if runs < 0:
        raise InputError("must be >= 0", field="--runs")


def tune_scenario(loaded: LoadedScenario, objective: str = "delay-margin", params: list[str] | None = None,
                  bounds: list[str] | None = None, constraints: list[str] | None = None, budget: float = 30.0,
                  tau: float | None = None, horizon: float = 200.0, say: Callable[[str], None] = lambda _: None,
                  seed: int = 0) -> dict:
    """The search and the checks of the chosen point (no file written)."""
    constraints = list(constraints if constraints is not None else ["string-stable", "tracking"])
    kind = getattr(loaded.scenario, "kind", "platoon")
    if kind != "platoon":
        raise InputError(f"tune covers platoon scenarios, not kind = {kind!r}", source=loaded.source, field="kind")
    model = build_model(loaded)
    family = family_of(loaded, model)
    chosen = choose(family, params, bounds)
    tau_n = nominal_delay(loaded) if tau is None else float(tau)
    limits = (float(model.vehicles.u_min[1:].max()), float(model.vehicles.u_max[1:].min()))
    problem = Problem(family, chosen, objective, tuple(constraints), tau_n, profile=LeaderProfile(model),
                      u_limits=limits)
    original = problem.measure(family.initial())
    problem.tracking_limit = original["tracking"]
    say(f"{loaded.scenario.name}: {family.notes}; tuning {', '.join(p.key for p in chosen)} for {objective} "
        f"at the nominal delay {tau_n:g} s, constraints: {', '.join(constraints) or 'none'}")
    start = time.perf_counter()
    if objective == "pareto":
        search = pareto(problem, budget, seed=seed)
        candidates = sorted(search["front"], key=lambda t: -problem.delay_of(t))
    else:
        search = optimize(problem, budget, seed=seed)
        feasible = [t for t in search["trials"] if problem.violation(t) == 0]
        candidates = sorted(feasible, key=lambda t: t["score"])
        search["front"] = front_of(problem, search["trials"])
    if not candidates:
        raise InputError("no trial met the constraints within the bounds and the budget (tune.json is not "
                         "written): widen --bounds, drop a --constraint or raise --budget", field="--constraint")
    say(f"  search: {len(search['trials'])} trials in {time.perf_counter() - start:.1f} s, "
        f"{len(search['front'])} on the Pareto front")
    timing = {"search": time.perf_counter() - start}
    mark = time.perf_counter()
    # u-max: the best candidates by simulation of the scenario itself, until one does not saturate
    _, before = verify.nominal_run(loaded, None)
    best, u_checks = None, []
    for trial in _distinct(candidates)[:CANDIDATES if "u-max" in constraints else 1]:
        _, check = verify.nominal_run(loaded, trial["values"])
        u_checks.append({"values": trial["values"], **check})
        if "u-max" not in constraints or check["within"]:
            best = trial
            break
    if best is None:
        raise InputError(f"the {len(u_checks)} best candidates all reach the actuator limits along the scenario's "
                         "leader profile (u-max): drop it or narrow --bounds", field="--constraint")
    values = best["values"]
    say("  chosen: " + ", ".join(f"{k} = {v:.4g}" for k, v in values.items()))
    timing["engine runs (u-max)"] = time.perf_counter() - mark
    mark = time.perf_counter()
    checks = {"string": verify.exact_string(problem, values), "u_max": u_checks[-1], "u_max_original": before}
    timing["string stability, exact"] = time.perf_counter() - mark
    mark = time.perf_counter()
    if family.name == "consensus":
        checks["cross_check"] = verify.consensus_cross_check(model, values)
        checks["cross_check_original"] = verify.consensus_cross_check(model, family.initial())
        timing["exact margin cross-check and LMI"] = time.perf_counter() - mark
        mark = time.perf_counter()
    checks["simulation"] = verify.simulate_near_margin(loaded, problem, values, best["margin"], horizon)
    timing["simulations near the margin"] = time.perf_counter() - mark
    tuned_trial = problem.measure(values)
    result = {"scenario": loaded.scenario.name, "source": loaded.source, "family": family.name,
              "objective": objective, "constraints": constraints, "nominal_delay": tau_n, "cap": problem.cap,
              "parameters": [{"key": p.key, "low": p.low, "high": p.high, "initial": p.initial, "unit": p.unit}
                             for p in chosen],
              "original": _public(problem, original), "chosen": _public(problem, tuned_trial),
              "checks": checks, "optimizer": search["optimizer"],
              "front": [_public(problem, t) for t in search["front"]],
              "trials": [_public(problem, t) for t in search["trials"]]}
    result["claims"] = claims(result)
    result["timing"] = timing
    return result


def _distinct(trials):
    seen, out = set(), []
    for t in trials:
        key = tuple(round(v, 12) for v in t["values"].values())
        if key not in seen:
            seen.add(key)
            out.append(t)
    return out


def _public(problem, trial: dict) -> dict:
    out = {k: trial[k] for k in ("values", "margin", "peak", "tracking", "u_peak", "u_trough") if k in trial}
    out["delay"] = problem.delay_of(trial)
    if "string_margin" in trial:
        out["string_margin"] = trial["string_margin"]
    for k in ("score", "pareto_bound"):
        if k in trial:
            out[k] = trial[k]
    out["feasible"] = problem.violation(trial) == 0
    return out


def claims(result: dict) -> dict:
    """What the chosen point is claimed to have, and whether each claim was confirmed."""
    chosen, original, checks = result["chosen"], result["original"], result["checks"]
    out = {"exact_margin": chosen["margin"], "exact_margin_original": original["margin"],
           "string_stable_at_nominal": checks["string"]["at_nominal"]["verdict"] == "stable",
           "string_margin": checks["string"]["string_margin"]["value"],
           "string_margin_confirmed": checks["string"]["string_margin"]["confirmed"],
           "string_amplification": chosen["peak"], "string_amplification_original": original["peak"],
           "simulation_agrees": checks["simulation"]["agrees"], "u_within_limits": checks["u_max"]["within"]}
    if math.isfinite(original["margin"]) and original["margin"] > 0:
        out["margin_ratio"] = chosen["margin"] / original["margin"]
    cross = checks.get("cross_check")
    if cross:
        out["exact_margin_cross_check"] = cross["exact_margin"]
        out["exact_margin_agrees"] = abs(cross["exact_margin"] - chosen["margin"]) <= 1e-6 * max(1.0, chosen["margin"])
        if "lmi" in cross:
            out["lmi_bound"] = cross["lmi"]["value"]
    return out


def write_tune_folder(result: dict, loaded: LoadedScenario, folder: Path, runs: int = 20, backend=None,
                      say: Callable[[str], None] = lambda _: None) -> dict:
    """tuned.toml, original.toml, tune.json, the verification campaign and report.html into ``folder``."""
    from .report import write_tune_report

    folder = Path(folder)
    values = result["chosen"]["values"]
    tuned = verify.with_values(loaded, values)
    (folder / "tuned.toml").write_text(dump(tuned.scenario))
    (folder / "original.toml").write_text(dump(loaded.scenario))
    mark = time.perf_counter()
    if runs > 0:
        result["verification"] = verification_campaign(folder, result, runs, backend)
        result.setdefault("timing", {})["verification campaign"] = time.perf_counter() - mark
        v = result["verification"]
        say(f"  verification, {runs} runs each under the scenario's network: spacing-error p95 "
            f"{v['original']['spacing_error_max_p95']:.3f} m (original), {v['tuned']['spacing_error_max_p95']:.3f} m "
            f"(tuned)")
    mark = time.perf_counter()
    write_tune_report(result, loaded, folder)
    result.setdefault("timing", {})["report"] = time.perf_counter() - mark
    (folder / "tune.json").write_text(json.dumps(finite(result), indent=2) + "\n")
    return result


def verification_campaign(folder: Path, result: dict, runs: int, backend) -> dict:
    """The original and the tuned values as the two zipped points of a campaign (campaign/)."""
    from ..campaign import build_campaign, make_backend, run_campaign

    original = result["original"]["values"]
    tuned = result["chosen"]["values"]
    # the parameters that moved (with --params the others keep their value: a point twice is refused)
    vary = [f"{k}={original[k]!r},{tuned[k]!r}" for k in tuned if original[k] != tuned[k]]
    if not vary:
        raise InputError("the chosen values are the scenario's own: nothing to verify (give --runs 0)",
                         field="--runs")
    campaign = build_campaign(str(folder / "original.toml"), vary, True, runs, runs)
    own = backend is None
    backend = make_backend(None, None) if own else backend
    try:
        out = run_campaign(campaign, folder / "verification", backend)
    finally:
        if own:
            backend.close()
    rows = sorted(out.rows, key=lambda r: r["point"])
    keep = ("spacing_error_max_p95", "spacing_error_max_mean", "spacing_error_rms_p95", "min_gap_p5",
            "collisions_mean", "runs")
    summary = {name: {k: row.get(k) for k in keep} for name, row in zip(("original", "tuned"), rows)}
    summary["tuned_no_worse"] = bool(summary["tuned"]["spacing_error_max_p95"]
                                     <= summary["original"]["spacing_error_max_p95"] * (1 + 1e-9))
    summary["folder"] = "verification"
    summary["backend"] = out.backend
    return summary
