"""`platoonlab certify`: every applicable delay bound of a scenario, each against the exact
margin of its own delay class.

For the PLEXE laws (CACC, PLOEG, FLATBED, ACC, CONSENSUS): their cascade, run/certify_cascade.py.
For the seed's protocol (``adaptive-sync`` / ``linear-consensus``) and the resilient
controller, from the scenario's topology, lags and gains (docs/certificates.md):

1. exact margins (analysis/exact_margin.py): one constant delay on every link (per
   eigenvalue of the coupling in closed form when the vehicles are identical, a crossing
   search with a root count otherwise) and the sampled-and-held age tau(t) = t mod h
   (spectral radius); the spectral collocation (analysis/spectrum.py, M = 24) evaluated on
   both sides of the constant margin as a cross-check;
2. the sound condition, the reference Jensen LMI (analysis/certificates.py; one small LMI
   per eigenvalue when the vehicles are identical, analysis/modal.py), for three delay
   classes, each searched by bisection bracketed by the exact margin of a member of its
   class: constant delays (the constant margin), rate <= h/2 (contains every constant delay:
   the constant margin), any variation in [0, h] (contains the constants and t mod h: the
   smaller of the two). Ratio bound / exact reported; a sound bound above it is a FINDING;
3. simulations: by default two, just below and above the exact constant margin (the
   simulation must converge, then diverge); ``empirical=True``: the bisections of
   run/delay_margin.py for the constant, sinusoid and sawtooth families;
4. the L2 gain at constant delays <= ``tau`` (exact, frequency domain) and, on request, the
   reference LMI's bound over time-varying ones; string stability at ``tau``;
5. ``printed=True`` only: the seed's Theorems 1-3 as transcribed (analysis/seed_theorems.py),
   each ``"sound": false`` with why, never accepted, compared with the same exact margins.

Gains: ``initial`` (the scenario's; for adaptive-sync the adaptation starts there),
``final`` (the gains a run of the scenario converged to) or ``box`` (every gain between
its initial and final value: the adaptive law's gains never decrease, so a run's gains
stay in that box; the 8 corners are certified with one functional, see closed_loop.py).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..analysis.certificates import (l2_gain_at_constant_delay, largest_certified_delay,
                                     largest_certified_delay_over_vertices, largest_modal_certified_delay,
                                     reference_l2_gain, reference_stability)
from ..analysis.closed_loop import GROUPINGS, box_vertices, consensus_closed_loop, resilient_closed_loop
from ..analysis.exact_margin import exact_delay_margin, sampled_data_margin
from ..analysis.modal import shared_modal_form
from ..analysis.seed_theorems import largest_theorem3_delay, theorem1_condition, theorem2
from ..analysis.spectrum import COLLOCATION_POINTS, roots_near
from ..analysis.string_stability import peak_gains
from ..control.adaptive_sync import AdaptiveSync
from ..control.resilient import ResilientConsensus
from ..core.errors import InputError
from ..core.jsonvalues import finite
from ..core.rng import run_keys
from ..engine import simulate
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario
from .certify_cascade import certify_cascade, is_cascade
from .delay_margin import converges, empirical_delay_margin, fixed_gain_controller, prescribed_variant

GAIN_CHOICES = ("initial", "final", "box")
ETA_GRID = (0.1, 1.0, 10.0)
SEARCH_TOP = 2.0  # [s] the searches' ceiling where no exact margin brackets them
CLASSES = {  # delay family -> (rate bound as a function of h, class, member margins that bound it)
    "constant": (0.0, "constant delays tau in [0, h]", ("constant",)),
    "sinusoid": (lambda h: h / 2, "tau(t) in [0, h], rate <= h/2 (e.g. h/2 (1 + sin t)); contains every "
                 "constant delay <= h", ("constant",)),
    "sawtooth": (None, "tau(t) in [0, h], any rate (e.g. t mod h, sampled and held); contains every constant "
                 "delay <= h and t mod h", ("constant", "sampled")),
}

# The largest reference LMI certify solves (one functional over every vertex): interior-point
# SDP solves grow steeply with it, and certify runs ~25-30 of them (a bisection per delay
# class). Measured with Clarabel on this 2-core machine, `--grouping common` on lpf-trapezoid
# (the whole reference-LMI step, load 2-4): 2 followers (105 variables, 18 rows) 1.9 s,
# 3 (225, 27) 4.8 s, 4 (390, 36) 20 s, 5 (600, 45) 166 s, 7 (1155, 63) 11 min; 3 followers
# with --gains box (8 vertices: 225 variables, 216 rows) 187 s; per-link, 7 followers (6237,
# 294) most of an hour. Above these limits certify refuses at once: whatever it accepts ends
# within a minute (benchmarks/hostile.py).
MAX_LMI_VARIABLES = 400
MAX_LMI_ROWS = 40


def check_lmi_size(loops, grouping: str, modal: bool) -> dict:
    """The reference LMI's size (decision variables P, Q_k, R_k; rows over every vertex); an
    InputError naming --grouping when it is above the limits (the modal path is always small)."""
    n, K = loops[0].size, len(loops[0].terms)
    size = {"variables": (1 + 2 * K) * n * (n + 1) // 2, "rows": len(loops) * (K + 1) * n,
            "delay_terms": K, "states": n, "vertices": len(loops), "modal": modal}
    if not modal and (size["variables"] > MAX_LMI_VARIABLES or size["rows"] > MAX_LMI_ROWS):
        vertices = f" x {len(loops)} vertices" if len(loops) > 1 else ""
        others = {"single": "identical vehicles (their LMI splits into modes)",
                  "common": "--grouping single", "per-link": "--grouping single or common"}[grouping]
        ways = [others, "fewer followers"] + (["--gains initial"] if len(loops) > 1 else [])
        raise InputError(
            f"{grouping}: the reference LMI has {size['variables']} variables and {size['rows']} rows ({K} delay "
            f"terms x {n} states{vertices}), above certify's limit of {MAX_LMI_VARIABLES} variables and "
            f"{MAX_LMI_ROWS} rows (certify would not end within a minute: 600 variables took 3 min, 1155 took "
            f"11); use {' or '.join(ways)}", field="--grouping")
    return size


def _consensus_gains(loaded: LoadedScenario, model, choice: str) -> tuple[list[np.ndarray], dict]:
    ctrl = model.controller
    initial = ctrl.initial_gains.T  # (E, 3)
    if choice == "initial" or not ctrl.adaptive:
        note = "initial gains" if ctrl.adaptive else "fixed gains"
        return [initial], {"at": "initial" if ctrl.adaptive else "fixed", "note": note, "values": initial.tolist()}
    result = simulate(build_model(loaded), run_keys(loaded.scenario.seed, 1))
    final = result.gains[-1, 0]  # (E, 3)
    if not np.all(np.isfinite(final)):
        raise InputError("the run's adaptive gains diverged: nothing to certify at them", field="controller")
    if choice == "final":
        return [final], {"at": "final", "note": "gains at the end of a run of the scenario", "values": final.tolist()}
    corners = box_vertices(initial, final)
    distinct = [c for k, c in enumerate(corners) if not any(np.array_equal(c, o) for o in corners[:k])]
    return distinct, {
        "at": "box", "note": "8 corners of the box [initial, final] (all links together)",
        "low": initial.tolist(), "high": final.tolist()}


def closed_loops(loaded: LoadedScenario, gains: str = "initial", grouping: str = "single"):
    """(controller kind, closed loops (vertices), gains record, controllers to simulate) of a scenario.

    The simulated controllers are the fixed-gain laws at the certified gains (for a box:
    its low and high corner), or None for the scenario's own controller.
    """
    if gains not in GAIN_CHOICES:
        raise InputError(f"must be one of {', '.join(GAIN_CHOICES)}", field="--gains")
    if grouping not in GROUPINGS:
        raise InputError(f"must be one of {', '.join(GROUPINGS)}", field="--grouping")
    kind = getattr(loaded.scenario, "kind", "platoon")
    if kind != "platoon":
        raise InputError(f"certificates cover platoon scenarios, not kind = {kind!r}", source=loaded.source, field="kind")
    model = build_model(loaded)
    ctrl, links, lag = model.controller, model.links, model.vehicles.lag
    if isinstance(ctrl, AdaptiveSync):
        vertices, record = _consensus_gains(loaded, model, gains)
        ends = [vertices[0], vertices[-1]] if len(vertices) > 1 else vertices
        return ("consensus", [consensus_closed_loop(links, lag, v, grouping) for v in vertices], record,
                [fixed_gain_controller(links, v) for v in ends])
    if isinstance(ctrl, ResilientConsensus):
        if np.any(ctrl.d_speed != 0):
            raise InputError("Theorem 3 covers constant spacing only", field="spacing.type")
        loop = resilient_closed_loop(links, lag, ctrl.b, ctrl.k, grouping)
        return "resilient", [loop], {"at": "fixed", "note": "b and k of the scenario",
                                     "b": np.asarray(ctrl.b).tolist(), "k": np.asarray(ctrl.k).tolist()}, [None]
    raise InputError("certificates cover the seed's protocol (adaptive-sync / linear-consensus), "
                     "resilient-consensus and the PLEXE laws (cacc, ploeg, flatbed, acc, consensus)",
                     field="controller.type")


def time_domain_peaks(loaded: LoadedScenario, tau: float, controller: dict | None = None) -> list[float]:
    """max_t |spacing error| of each follower under the scenario's leader, every link delayed tau."""
    variant = prescribed_variant(loaded, {"type": "constant", "value": tau}, keep_leader=True, controller=controller)
    e = np.abs(simulate(build_model(variant), run_keys(0, 1)).spacing_error[:, 0])
    return [float(x) for x in e.max(axis=0)]



class _Steps:
    """Progress over the certify steps: ``progress(done, total, label)`` and wall time per step."""

    def __init__(self, total: int, progress: Callable[[int, int, str], None] | None):
        self.total, self.done, self.progress, self.timing = total, 0, progress, {}
        self._start = time.perf_counter()

    def begin(self, label: str) -> None:
        self._label, self._start = label, time.perf_counter()
        if self.progress:
            self.progress(self.done, self.total, label)

    def noting(self, prefix: str):
        """A reference condition that shows each solve's delay bound h in the step's label."""
        count = [0]

        def condition(loops, h, d, **kwargs):
            count[0] += 1
            if self.progress:
                self.progress(self.done, self.total, f"{prefix}: solve {count[0]}, h = {h:.4f} s")
            return reference_stability(loops, h, d, **kwargs)
        return condition

    def end(self) -> None:
        self.timing[self._label] = time.perf_counter() - self._start
        self.done += 1
        if self.progress:
            self.progress(self.done, self.total, self._label)


def _class_reference(delays: str, exact: dict) -> tuple[float, str]:
    members = CLASSES[delays][2]
    pairs = [(np.inf if exact[m].get("at_least") else exact[m]["value"], m) for m in members]
    value, member = min(pairs)
    return value, {"constant": "constant delay (exact, characteristic roots)",
                   "sampled": "tau(t) = t mod h (exact, sampled-data spectral radius)"}[member]


NEAR = {"displacement": 1e-9, "growth_limit": 1e15}  # [m], factor: room for a cascade's transient


def _near_exact(loaded, exact: float, dt: float, horizon: float, laws) -> dict:
    """The simulation just below and just above the exact constant margin: must converge, then diverge.
    (The discrete-time loop holds its input over a step: its margin sits about dt below.) The
    followers start 1e-9 m off with room for 1e15-fold growth: a long cascade (P-F, 11
    followers) amplifies a displacement ~1e12-fold near the margin before it decays."""
    if not np.isfinite(exact) or exact <= 0:
        tau = SEARCH_TOP
        ok = all(converges(loaded, tau, "constant", horizon, law, **NEAR) for law in laws)
        return {"below": tau, "converges_below": ok, "above": None, "diverges_above": None, "agrees": ok}
    below, above = min(0.95 * exact, exact - 2 * dt), max(1.05 * exact, exact + dt)
    below = max(below, 0.5 * exact)
    conv = all(converges(loaded, below, "constant", horizon, law, **NEAR) for law in laws)
    div = not all(converges(loaded, above, "constant", horizon, law, **NEAR) for law in laws)
    return {"below": below, "converges_below": conv, "above": above, "diverges_above": div,
            "agrees": bool(conv and div), "horizon": horizon}


def certify_scenario(loaded: LoadedScenario, tau: float = 0.15, horizon: float = 300.0, gains: str = "initial",
                     grouping: str = "single", say: Callable[[str], None] = lambda _: None, printed: bool = False,
                     empirical: bool = False, l2_bound: bool = False,
                     progress: Callable[[int, int, str], None] | None = None) -> dict:
    if getattr(loaded.scenario, "kind", "platoon") == "platoon" and is_cascade(build_model(loaded)):
        _plexe_options(gains, grouping, printed, empirical, l2_bound)
        return certify_cascade(loaded, tau, horizon, scenario_delay(loaded), say, progress)
    kind, loops, gain_record, simulated_laws = closed_loops(loaded, gains, grouping)
    loop = loops[0]
    forms = shared_modal_form(loops) if grouping == "single" else None
    lmi_size = check_lmi_size(loops, grouping, forms is not None)
    steps = _Steps(5 + (1 if empirical else 0) + (1 if printed else 0) + (1 if l2_bound else 0), progress)
    result = {"scenario": loaded.scenario.name, "controller": kind, "gains": gain_record, "grouping": grouping,
              "q": loop.q, "m": loop.m, "states": loop.size, "printed": printed, "lmi_size": lmi_size,
              "delay_free_abscissa": max(lp.delay_free_abscissa() for lp in loops)}
    say(f"{loaded.scenario.name}: {kind} closed loop, {loop.size} states, q = {loop.q}, m = {loop.m} "
        f"(delay terms on leader links, on neighbour links), {len(loops)} vertex(es), {gain_record['note']}")

    steps.begin("exact margins")
    margins = [exact_delay_margin(lp) for lp in loops]
    constant = min(margins, key=lambda m: m.value)
    sampled = min((sampled_data_margin(lp) for lp in loops), key=lambda m: m.value)
    exact = {"constant": constant.summary(), "sampled": sampled.summary()}
    result["exact"] = exact
    result["exact_constant"] = constant.value
    steps.end()
    say(f"  exact margin, one constant delay on every link: {_margin_text(constant.value)} [{constant.method}]; "
        f"sampled and held (t mod h): {_margin_text(sampled.value, exact['sampled'].get('at_least'))}")

    delay = scenario_delay(loaded)
    result["scenario_delay"] = delay
    if delay is not None:
        state = ("stable there" if delay["value"] < constant.value
                 else "UNSTABLE there: above the exact margin")
        say(f"  this scenario's delay: {delay['value']:.4f} s ({delay['how']}); with one constant delay on every "
            f"link the loop is {state}")
    say("  (LMI check: the largest eigenvalue of the LMIs recomputed at the solver's matrices; < 0: they hold)")

    steps.begin("collocation cross-check")
    result["collocation"] = _collocation(loops, margins)
    steps.end()
    col = result["collocation"]
    if col["rightmost"]:
        say(f"  cross-check, spectral collocation M = {col['M']}: Re of the roots nearest {col['near']}: "
            + ", ".join(f"{r:+.2e} at {t:.4f} s" for t, r in zip(col["at"], col["rightmost"]))
            + ("" if col["agrees"] else "  (disagrees: see docs/certificates.md, repeated roots)"))

    steps.begin("reference LMI")
    bounds, matrices = [], {}
    for delays, (d, label, _) in CLASSES.items():
        ref_value, ref_member = _class_reference(delays, exact)
        cert, top = _reference_bound(loops, forms, d, ref_value, [m.details.get("modes") for m in margins],
                                     steps.noting(f"reference LMI, {delays} delays"))
        entry = _entry(cert, delays, label, ref_value, ref_member, top)
        bounds.append(entry)
        _keep(matrices, cert, delays)
        say(_line(entry))
    steps.end()

    steps.begin("simulations near the exact margin")
    dt = float(loaded.scenario.simulation.dt)
    result["simulation_near_exact"] = _near_exact(loaded, constant.value, dt, horizon, simulated_laws)
    steps.end()
    near = result["simulation_near_exact"]
    say(f"  simulation (constant delay): converges at {near['below']:.4f} s: {near['converges_below']}"
        + (f", diverges at {near['above']:.4f} s: {near['diverges_above']}" if near["above"] else ""))

    if empirical:
        steps.begin("empirical margins")
        emp = {fam: min(empirical_delay_margin(loaded, fam, high=4.0 if fam == "sinusoid" else SEARCH_TOP,
                                               duration=horizon, controller=law) for law in simulated_laws)
               for fam in ("constant", "sinusoid", "sawtooth")}
        result["empirical"] = {"constant": emp["constant"], "sinusoid_bound": emp["sinusoid"],
                               "sawtooth_bound": emp["sawtooth"], "horizon": horizon}
        for b in bounds:
            b["empirical"] = emp[b["delays"]]
            b["exceeds_empirical"] = bool(b["lmis_hold"] and b["value"] > b["empirical"] + 0.01)
        steps.end()
        say(f"  empirical margins (simulation): constant {emp['constant']:.3f} s, sinusoid bound "
            f"{emp['sinusoid']:.3f} s, sawtooth bound {emp['sawtooth']:.3f} s")
    result["bounds"] = bounds

    if printed:
        steps.begin("printed theorems (as transcribed)")
        result["printed_conditions"] = _printed(kind, loops, exact, matrices, say)
        steps.end()

    steps.begin("L2 gain and string stability")
    if kind == "consensus" and len(loops) == 1:
        result["attenuation"] = _attenuation(loop, tau, constant.value, say, printed)
        if tau < constant.value:
            result["string_stability"] = _string_stability(loaded, gain_record, tau, simulated_laws[0], say)
        else:  # string stability of an unstable loop means nothing: say the loop is unstable instead
            result["string_stability"] = {"tau": tau, "unstable": True, "exact_margin": constant.value}
            say(f"  string stability at {tau:g} s: not assessed, the loop itself is unstable at that delay "
                f"(exact margin {constant.value:.4f} s); try --tau below it")
    steps.end()
    if l2_bound and kind == "consensus" and len(loops) == 1:
        steps.begin("reference L2 gain (LMI)")
        ref = reference_l2_gain(loop, tau)
        result["attenuation"]["reference"] = ref.summary()
        steps.end()
        say(f"  reference L2 gain bound (time-varying delays <= {tau:g} s): {ref.value:.3f} [{ref.solve_time:.1f} s]")
    result["findings"] = _findings(result)
    result["matrices"] = matrices
    result["timing"] = steps.timing
    return result


def _plexe_options(gains: str, grouping: str, printed: bool, empirical: bool, l2_bound: bool) -> None:
    """What certify_cascade does not take: one line naming the option (the PLEXE laws' gains are
    fixed, one delay on every link, and the seed's theorems and LMIs are the consensus family's)."""
    for flag, given in (("--printed", printed), ("--empirical", empirical), ("--l2-bound", l2_bound)):
        if given:
            raise InputError("is for the seed's protocol and the resilient controller, not the PLEXE laws "
                             "(docs/certificates.md, \"PLEXE loops\")", field=flag)
    if gains != "initial":
        raise InputError("the PLEXE laws' gains are fixed: only initial applies", field="--gains")
    if grouping != "single":
        raise InputError("the PLEXE loops are certified with one delay on every link: only single applies",
                         field="--grouping")


def _margin_text(value: float, at_least: bool = False) -> str:
    """An exact margin, "none" when the loop is stable at every delay, ">= x" when the scan stopped at x."""
    if not np.isfinite(value):
        return "none (stable at every delay)"
    return f">= {value:g} s (stable to the scan's end)" if at_least else f"{value:.4f} s"


def scenario_delay(loaded: LoadedScenario) -> dict | None:
    """The largest delay this scenario's network gives its links without losses [s], and how:
    a beacon's information age is at most its period plus its latency (a lost beacon adds a
    period each); a prescribed delay its own maximum. None when it has no such bound (a
    latency trace, an 802.11p channel, a random walk)."""
    net = loaded.scenario.network
    kind = getattr(net, "type", None)
    if kind == "beacon":
        if getattr(net, "channel", None) is not None:
            return None

        def top(latency):
            return {"constant": lambda x: x.value, "uniform": lambda x: x.high}.get(latency.type, lambda x: None)(latency)

        tops = [top(net.latency)] + [top(o.latency) for o in net.links if getattr(o, "latency", None) is not None]
        if any(t is None for t in tops):
            return None
        lossy = getattr(net.loss, "type", "none") != "none"
        return {"value": float(net.period + max(tops)),
                "how": "information age: beacon period + largest latency" + (", more when beacons are lost"
                                                                              if lossy else "")}
    bound = {"constant": lambda x: x.value, "sinusoid": lambda x: x.mean + x.amplitude,
             "sawtooth": lambda x: x.high}
    delays = [net.delay] + [o.delay for o in getattr(net, "links", []) if getattr(o, "delay", None) is not None]
    if any(getattr(d, "type", None) not in bound for d in delays):
        return None
    return {"value": float(max(bound[d.type](d) for d in delays)), "how": f"prescribed {net.delay.type} delay, "
                                                                            "its maximum over the links"}


def _collocation(loops, margins) -> dict:
    """Cross-check by collocation (analysis/spectrum.py, M points): the collocated roots nearest
    the exact crossing j w, just below and just above the exact margin, of the binding vertex."""
    binding = min(range(len(loops)), key=lambda k: margins[k].value)
    exact, w = margins[binding].value, margins[binding].frequency
    if not np.isfinite(exact) or exact <= 0 or not np.isfinite(w):
        return {"M": COLLOCATION_POINTS, "at": [], "rightmost": [], "agrees": None}
    at = [0.98 * exact, 1.02 * exact]
    values = [float(roots_near(loops[binding], t, 1j * w).real.max()) for t in at]
    return {"M": COLLOCATION_POINTS, "at": at, "near": f"j {w:.4f} rad/s", "rightmost": values,
            "agrees": bool(values[0] < 0 < values[1])}


def _reference_bound(loops, forms, d, class_margin: float, mode_details, condition=reference_stability):
    """The reference bound, bracketed just above the exact margin of its class (a sound bound must
    stay below; the bracket's top is tried first, so one above it would show as a FINDING)."""
    top = min(SEARCH_TOP if d is None or not callable(d) else 1.99, 1.05 * class_margin) \
        if np.isfinite(class_margin) else SEARCH_TOP
    resolution = max(1e-3, min(0.005, 0.01 * top))
    cap = top if not np.isfinite(class_margin) else None  # no exact margin above: the ceiling is a cap
    if forms is not None:
        modes = mode_details[0] or []
        highs = [min(top, 1.05 * m["value"]) if np.isfinite(m["value"]) else top for m in modes] or None
        if highs is not None and len(highs) != len(forms[0].distinct()):
            highs = None
        return largest_modal_certified_delay(forms, d, top, resolution, highs), cap
    if len(loops) == 1:
        return largest_certified_delay(condition, loops, d, high=top, resolution=resolution,
                                       first_guess=0.85 * top), cap
    return largest_certified_delay_over_vertices(condition, loops, d, high=top, resolution=resolution), cap


def _entry(cert, delays: str, label: str, ref_value: float, ref_member: str, cap: float | None = None) -> dict:
    """The certificate's summary in its class; ``search_cap`` [s] when the bound reached the
    search's ceiling with no exact margin above it (the true bound is at least that: a cap)."""
    entry = cert.summary()
    ratio = cert.value / ref_value if np.isfinite(ref_value) and ref_value > 0 else None
    capped = cap is not None and cert.feasible and cert.value >= cap - 1e-9
    entry.update({"delays": delays, "class": label, "exact_of_class": ref_value, "exact_member": ref_member,
                  "ratio": ratio, "search_cap": cap if capped else None,
                  "exceeds_exact": bool(cert.feasible and np.isfinite(ref_value) and cert.value > ref_value + 1e-3)})
    return entry


def _keep(matrices: dict, cert, delays: str) -> None:
    if cert.matrices:
        def listed(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, dict):
                return {k: listed(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [listed(x) for x in v]
            return v
        matrices[f"{cert.condition} / {delays}"] = listed(cert.matrices)


def bound_text(entry: dict) -> str:
    """tau* as a number, or ">= cap (search cap)" when the search stopped at its ceiling."""
    if entry.get("search_cap") is not None:
        return f">= {entry['search_cap']:g} s (search cap)"
    return "—" if entry["value"] is None else f"{entry['value']:.4f} s"


def _line(entry: dict) -> str:
    ratio = "" if entry["ratio"] is None else f", {entry['ratio']:.2f} of the exact {entry['exact_of_class']:.4f} s"
    tag = "sound" if entry["sound"] else "NOT SOUND"
    verdict = "accepted" if entry["accepted"] else ("LMIs hold, not a certificate" if entry["lmis_hold"]
                                                    else "not certified")
    flag = "  ABOVE THE EXACT MARGIN" if entry["exceeds_exact"] else ""
    return (f"  {entry['condition']:28s} {entry['delays']:8s} tau* {bound_text(entry)}{ratio} [{tag}, "
            f"{verdict}, {entry['solver']}, LMI check {entry['margin']:.1e}, {entry['solve_time']:.1f} s]{flag}")


def _printed(kind: str, loops, exact: dict, matrices: dict, say) -> list[dict]:
    """The seed's theorems as transcribed: computed, compared, never accepted."""
    out = []
    families = (("constant", 0.0), ("sinusoid", lambda h: h / 2))
    for delays, d in families:
        ref_value, ref_member = _class_reference(delays, exact)
        high = SEARCH_TOP if delays == "constant" else 1.99  # not capped: a bound above the margin must show
        if kind == "consensus":
            search = largest_certified_delay if len(loops) == 1 else largest_certified_delay_over_vertices
            cert = search(theorem1_condition, loops, d, high=high)
        else:
            cert = largest_theorem3_delay(loops[0], d, high=high)
        entry = _entry(cert, delays, CLASSES[delays][1], ref_value, ref_member,
                       high if not np.isfinite(ref_value) else None)
        out.append(entry)
        _keep(matrices, cert, delays)
        say(_line(entry))
    if kind == "consensus" and len(loops) == 1:  # eta is provably immaterial (seed_theorems.py): shown once
        grid = [{"eta": eta, "tau": largest_certified_delay(theorem1_condition, loops, 0.0, high=SEARCH_TOP,
                                                            resolution=0.01, eta=eta).value} for eta in ETA_GRID]
        out.append({"condition": "theorem 1 eta grid", "eta_grid": grid, "sound": False,
                    "why": "as transcribed; eta cancels out (Q -> eta Q)"})
        say("  theorem 1 (as transcribed) over eta: " + ", ".join(f"eta {g['eta']:g}: {g['tau']:.3f} s" for g in grid))
    return out


def _attenuation(loop, tau: float, margin: float, say, printed: bool) -> dict:
    """The exact L2 gain w -> x at constant delays <= tau (frequency domain); Theorem 2's gamma
    (as transcribed) only when printed; the reference LMI bound is added on request."""
    stable = tau < margin  # the frequency-domain gain means something only where the loop is stable
    exact = max(l2_gain_at_constant_delay(loop, t) for t in np.linspace(0.0, tau, 4)) if stable else None
    out = {"tau": tau, "exact_at_constant_delays": exact}
    text = f"{exact:.3f}" if stable else "unstable at this delay (exact margin)"
    if printed:
        th2 = theorem2(loop, tau)
        out["theorem2"] = th2.summary()
        out["theorem2_below_exact"] = bool(stable and th2.feasible and th2.value < exact)
        text += f"; theorem 2 (as transcribed, not sound) gamma* = {th2.value:.3g}"
    say(f"  L2 gain w -> x, constant delays <= {tau:g} s (exact): {text}")
    return out


def _string_stability(loaded: LoadedScenario, gain_record: dict, tau: float, law, say) -> dict:
    """Frequency-domain spacing-error peaks (one gain vector per vehicle: its first link's)
    and the simulated peaks under the scenario's leader, every link delayed tau."""
    model = build_model(loaded)
    links = model.links
    gains = np.asarray(gain_record["values"])
    per_vehicle = np.zeros((links.n, 3))
    uniform = True
    for i in range(1, links.n):
        mine = gains[links.receiver == i]
        per_vehicle[i] = mine[0]
        uniform &= bool(np.allclose(mine, mine[0]))
    peaks = peak_gains(links.adjacency(), model.vehicles.lag, per_vehicle, tau)
    simulated = time_domain_peaks(loaded, tau, law)
    say("  spacing-error peak gains |E_i/X_0|: " + ", ".join(f"{x:.3f}" for x in peaks))
    say("  simulated peak |e_i| [m]: " + ", ".join(f"{x:.3f}" for x in simulated))
    return {"tau": tau, "peak_spacing_error_gain": [float(x) for x in peaks],
            "strictly_string_stable": bool(np.all(np.diff(peaks) <= 1e-9)),
            "gains_per_vehicle": "as the links" if uniform else "first link of each receiver (links differ)",
            "time_domain_peak_error": simulated,
            "time_domain_ratios": [b / a if a > 0 else float("nan") for a, b in zip(simulated[:-1], simulated[1:])]}


def _findings(result: dict) -> list[str]:
    out = []
    for b in result["bounds"]:  # sound conditions: above the exact margin of the class is a bug
        if b["exceeds_exact"]:
            out.append(f"{b['condition']} ({b['delays']} delays) certifies {b['value']:.4f} s, above the exact "
                       f"margin {b['exact_of_class']:.4f} s of a member of its class: a bug, please report it")
        elif b.get("exceeds_empirical"):
            out.append(f"{b['condition']} ({b['delays']} delays) certifies {b['value']:.3f} s, above the "
                       f"empirical margin {b['empirical']:.3f} s")
    near = result.get("simulation_near_exact")
    if near and not near["agrees"]:
        out.append(f"the simulation does not bracket the exact margin {result['exact_constant']:.4f} s "
                   f"(converges at {near['below']}: {near['converges_below']}, diverges at {near['above']}: "
                   f"{near['diverges_above']})")
    for b in result.get("printed_conditions", []):
        if b.get("lmis_hold") and b.get("exceeds_exact"):
            out.append(f"{b['condition']} ({b['delays']} delays) gives {b['value']:.3f} s, "
                       f"{b['ratio']:.1f}x the exact margin {b['exact_of_class']:.4f} s of its class: not a bound")
    att = result.get("attenuation")
    if att and att.get("theorem2_below_exact"):
        out.append(f"theorem 2 (as transcribed) gives gamma* = {att['theorem2']['value']:.3g}, below the exact L2 "
                   f"gain {att['exact_at_constant_delays']:.3f} at a constant delay: not a bound")
    return out


def write_certificate_files(result: dict, folder: Path) -> Path:
    """certificate.json and plots/ into ``folder`` (not atomic: for a scratch folder)."""
    from ..report.certificate import write_certificate_plots

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "certificate.json").write_text(json.dumps(finite(result), indent=2) + "\n")
    write_certificate_plots(result, folder / "plots")
    return folder
