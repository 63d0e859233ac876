"""`platoonlab certify` for the PLEXE loops (CACC, PLOEG, FLATBED, ACC, CONSENSUS) and a controller
component that declares its linear form (KernelController.linear_form): a cascade
(docs/certificates.md, "PLEXE loops").

Each follower reads itself, its predecessor and the leader (P-F, L-P-F), so the platoon is the
cascade of analysis/linear_form.py (2): internal stability is each d_i's, and the beacons'
delay enters only n_i and m_i (the neighbours' motion), never d_i. What is certified, each
claim by two methods:

1. the exact delay margin (analysis/cascade.py (3), numpy.roots): infinite, confirmed by the
   Routh-Hurwitz test of every d_i (analysis/cascade_checks.py, arithmetic alone) and by the
   engine, the linear loop (zoh-linear plant, limits lifted) with every link delayed by the cap
   (it must converge);
2. the string margin tau_c, the largest constant delay up to which sup_w |G_i(jw)| <= 1 for
   followers i >= 2 (bisection on the grid-free test (4)), confirmed at 8 delays in [0, tau_c]
   by (4) and by a frequency sweep of |n_i / d_i| (<= 1 at 0.95 tau_c, > 1 at 1.05 tau_c);
3. string stability at ``tau`` (and at the scenario's own delay): (4)'s verdict, with the
   sweep's peak.

Not computed here, and why: the reference LMI of docs/certificates.md bounds a retarded
system's margin, and every delay of these loops is feed-forward (what it would bound is
infinite); with ``use_controller_acceleration`` the beacon carries the predecessor's command
u = T a' + a, a derivative of its state (a neutral term, outside that LMI).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..analysis.cascade import delay_margin, string_check, string_margin
from ..analysis.cascade_checks import SWEEP, TOLERANCE as STRING_TOLERANCE, confirm_string_margin, internal_stability, sweep_peak
from ..analysis.linear_form import require_cascade
from ..analysis.plexe_forms import plexe_form
from ..control.plexe import _PlexeBase
from ..core.errors import InputError
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario
from .delay_margin import converges

CAP = 5.0  # [s] the string margin is searched up to this (as `tune`'s cap)
NEAR = {"displacement": 1e-9, "growth_limit": 1e15}  # as certify.py: room for a cascade's transient
CURVE = np.logspace(-3, 1.5, 240)  # [rad/s] the |G_i(jw)| curves kept for the plot


def is_plexe(model) -> bool:
    return isinstance(model.controller, _PlexeBase)


def component_form(model):
    """A controller component's own linear form at the leader's initial speed (the
    equilibrium `tune` linearizes it around, tune/families.py), or None: not a component,
    or one that declares none (KernelController.linear_form)."""
    ctrl = model.controller
    declared = getattr(type(ctrl), "linear_form", None)
    if declared is None or not hasattr(ctrl, "kernel_data"):
        return None
    return declared(ctrl, float(model.leader_speed[0]))


def is_cascade(model) -> bool:
    """The loops certified here: the PLEXE laws, and any component with a linear form."""
    return is_plexe(model) or component_form(model) is not None


def cascade_form(model):
    """The loop's linear form at the scenario's parameters (InputError where it has none)."""
    form = component_form(model)
    if form is not None:
        require_cascade(model.links)
        return form
    ctrl = model.controller
    if ctrl.fallback.kind != "none":
        raise InputError("a fallback makes the law switch on stale links (not linear): certify covers "
                         "fallback.kind = \"none\"", field="controller.fallback.kind")
    require_cascade(model.links)
    return plexe_form(ctrl.name, ctrl.p, model.links, model.vehicles.lag, ctrl.dt)


def linear_variant(loaded: LoadedScenario, standing: bool = False) -> LoadedScenario:
    """The scenario on the linear plant (zoh-linear: no standstill, no reversing limit), as the
    form is. standing: the leader at 0 m/s, for a law that predicts over the beacon's age
    (CONSENSUS, whose form does not depend on the speed): the engine's history before t = 0 is
    the initial state standing still, so at speed v the prediction x_j + tau v starts tau v
    (139 m at 27.8 m/s and 5 s) off, and a kick that large makes vehicles swap places in
    |P_i - P_j| (outside the form; measured: the loop then runs away), while at 0 m/s that
    history is the equilibrium's."""
    import copy

    from ..scenario.load import validate

    data = copy.deepcopy(loaded.scenario.model_dump(mode="json", exclude_none=True))
    data["simulation"]["integrator"] = "zoh-linear"
    if standing:
        data["leader"] = {"type": "constant", "speed": 0.0}
    return LoadedScenario(validate(data, loaded.source), loaded.source, loaded.base_dir)


def _curve(form, tau: float) -> list[float]:
    from ..analysis.cascade import STRING_FIRST

    s = 1j * CURVE
    z = np.exp(-s * tau)
    best = np.zeros(CURVE.size)
    for group in form.distinct_followers(STRING_FIRST):
        d0, d1, n0, n1 = form.polynomials(group[0], tau)
        best = np.maximum(best, np.abs((n0(s) + z * n1(s)) / (d0(s) + z * d1(s))))
    return best.tolist()


def certify_cascade(loaded: LoadedScenario, tau: float, horizon: float, scenario_delay: dict | None,
                    say: Callable[[str], None] = lambda _: None,
                    progress: Callable[[int, int, str], None] | None = None) -> dict:
    """certificate.json's content for a PLEXE loop (module docstring)."""
    if not np.isfinite(tau):
        raise InputError("must be a finite delay [s]", field="--tau")
    model = build_model(loaded)
    form = cascade_form(model)
    component = not is_plexe(model)
    name = loaded.scenario.controller.type if component else model.controller.name
    timing, total, done = {}, 3, [0]

    def step(label, fn):
        if progress:
            progress(done[0], total, label)
        start = time.perf_counter()
        out = fn()
        timing[label] = time.perf_counter() - start
        done[0] += 1
        if progress:
            progress(done[0], total, label)
        return out

    result = {"scenario": loaded.scenario.name, "controller": name, "law": "component" if component else "plexe",
              "loop": "cascade",
              "states": 3 * (form.n - 1), "age_dependent": form.age_dependent, "scenario_delay": scenario_delay,
              "bounds": [], "lmi": "not computed: every delay of a PLEXE loop is feed-forward in the cascade "
                                   "(the bound would be of an infinite margin), and a beacon's command is a "
                                   "neutral term outside the reference LMI"}
    aged = "; coefficients depending on the delay, (2a)" if form.age_dependent else ""
    law = f"the component {name!r} (its linear_form)" if component else f"PLEXE {name.upper()}"
    say(f"{loaded.scenario.name}: {law}, a cascade of {form.n - 1} followers "
        f"(analysis/linear_form.py, eq. (2)){aged}")

    def margins():
        exact = delay_margin(form)
        routh = internal_stability(form)
        sim = None
        if routh["stable_at_every_delay"]:
            sim = converges(linear_variant(loaded, form.age_dependent), CAP, "constant", horizon, None, **NEAR)
        return exact, routh, sim

    exact, routh, sim = step("exact margin", margins)
    result["exact"] = {"constant": {"value": exact["value"], "method": "cascade, eq. (3) (numpy.roots)",
                                    "per_follower": exact["per_follower"]}}
    result["exact_constant"] = exact["value"]
    result["internal_stability"] = routh
    result["simulation_near_exact"] = {"below": CAP, "converges_below": sim, "above": None, "diverges_above": None,
                                       "agrees": bool(sim) if sim is not None else None, "horizon": horizon}
    text = "none (stable at every delay)" if not np.isfinite(exact["value"]) else f"{exact['value']:.4f} s"
    say(f"  exact margin, one constant delay on every link: {text} [(3)]; Routh-Hurwitz on every d_i: "
        f"{'stable' if routh['stable_at_every_delay'] else 'NOT confirmed'}; engine, every link delayed "
        f"{CAP:g} s: {'converges' if sim else 'does not converge' if sim is not None else 'not run'}")

    if exact["value"] <= 0.0:  # unstable without any delay: no string stability to speak of
        say("  the loop is UNSTABLE without delay (a d_i has a root in Re s >= 0): string stability not assessed")
        result.update({"string_margin": None, "string_stability": {}, "timing": timing,
                       "findings": [f"the loop is unstable without delay (Routh-Hurwitz: "
                                    f"{routh['stable_at_every_delay']})"]})
        return result

    def margin_of_strings():
        top = min(exact["value"], CAP)
        tau_c = string_margin(form, high=top * (1 - 1e-6), resolution=1e-3, fast=False)
        probes = [float(t) for t in np.linspace(0.0, tau_c, 8)]
        verdicts = [string_check(form, t)["verdict"] for t in probes]
        return tau_c, probes, verdicts, confirm_string_margin(form, tau_c, top)

    tau_c, probes, verdicts, sweep = step("string margin", margin_of_strings)
    if tau_c == 0.0 and verdicts[0] != "stable":
        # String unstable without delay (e.g. the IDM: |G_i(jw)| > 1 at low frequency): no
        # margin; the two methods confirm it at tau = 0 ((4)'s verdict, the sweep's peak > 1).
        result["string_margin"] = {"value": 0.0, "none": True, "cap": CAP, "verdict_at_zero": verdicts[0],
                                   "sweep_peak_at_zero": sweep["peak_below"],
                                   "sweep_frequency_at_zero": sweep["frequency_below"],
                                   "confirmed": bool(sweep["peak_below"] > 1.0 + STRING_TOLERANCE)}
        say(f"  string margin: none, string unstable without delay (grid-free (4): {verdicts[0]}; sweep peak "
            f"{sweep['peak_below']:.6f} at {sweep['frequency_below']:.3g} rad/s)")
    else:
        result["string_margin"] = {"value": tau_c, "none": False, "cap": CAP, "probes": probes, "verdicts": verdicts,
                                   "confirmed_by_4": all(v == "stable" for v in verdicts), "sweep": sweep,
                                   "confirmed": bool(all(v == "stable" for v in verdicts) and sweep["confirmed"])}
        at_cap = " (the search's cap: at least)" if sweep["at_cap"] else ""
        above = ("" if sweep["at_cap"] else
                 f", {sweep['peak_above']:.6f} at 1.05 tau_c ({sweep['frequency_above']:.3g} rad/s)")
        say(f"  string margin tau_c (stable and |G_i| <= 1 up to it, grid-free (4)): {tau_c:.4f} s{at_cap}; "
            f"(4) at 8 delays in [0, tau_c]: "
            f"{'all stable' if result['string_margin']['confirmed_by_4'] else verdicts}; "
            f"sweep: peak {sweep['peak_below']:.6f} at 0.95 tau_c{above}")

    def strings():
        out = {}
        delays = {"tau": tau}
        if scenario_delay is not None:
            delays["scenario_delay"] = float(scenario_delay["value"])
        for key, t in delays.items():
            if t > CAP:  # the grid-free test's intervals shrink as 1/tau: beyond the cap, not assessed
                out[key] = {"tau": t, "verdict": "not assessed (above the search's cap)", "per_follower": [],
                            "sweep_peak": None, "sweep_frequency": None}
                continue
            check = string_check(form, t)
            peak, w = sweep_peak(form, t)
            out[key] = {"tau": t, "verdict": check["verdict"], "per_follower": check["per_follower"],
                        "sweep_peak": peak, "sweep_frequency": w}
        out["curves"] = {"omega": CURVE.tolist(), "delays": {f"{t:.4g}": _curve(form, t) for t in
                                                              sorted({min(tau, CAP), 0.95 * tau_c, 1.05 * tau_c})}}
        return out

    result["string_stability"] = step("string stability", strings)
    for key in ("tau", "scenario_delay"):
        if key in result["string_stability"]:
            s = result["string_stability"][key]
            peak = "" if s["sweep_peak"] is None else f"; sweep peak sup |G_i| = {s['sweep_peak']:.6f}"
            say(f"  string stability at {s['tau']:g} s ({'--tau' if key == 'tau' else 'this scenario'}): "
                f"{s['verdict']} (grid-free (4)){peak}")
    result["findings"] = _findings(result)
    result["timing"] = timing
    result["sweep_points"] = int(SWEEP.size)
    return result


def _findings(result: dict) -> list[str]:
    out = []
    routh, exact = result["internal_stability"], result["exact_constant"]
    if routh["applies"] and routh["stable_at_every_delay"] != (not np.isfinite(exact)):
        out.append(f"Routh-Hurwitz ({routh['stable_at_every_delay']}) and (3) (margin {exact}) disagree")
    near = result["simulation_near_exact"]
    if near["agrees"] is False:
        out.append(f"the engine does not converge with every link delayed {near['below']:g} s")
    sm = result["string_margin"]
    if sm["none"] and not sm["confirmed"]:
        out.append(f"(4) says {sm['verdict_at_zero']} without delay, but the sweep's peak there is "
                   f"{sm['sweep_peak_at_zero']:.6f}")
    elif not sm["none"] and not sm["confirmed"]:
        out.append(f"the string margin {sm['value']:.4f} s is not confirmed (4 at [0, tau_c]: {sm['verdicts']}; "
                   f"sweep: {sm['sweep']})")
    for key in ("tau", "scenario_delay"):
        s = result["string_stability"].get(key)
        if s and s["sweep_peak"] is not None and (s["verdict"] == "stable") != (s["sweep_peak"] <= 1.0 + 1e-9):
            out.append(f"at {s['tau']:g} s the grid-free test says {s['verdict']} and the sweep's peak is "
                       f"{s['sweep_peak']:.6f}")
    return out
