"""`platoonlab certify`: every applicable delay bound of a scenario, side by side.

For the seed's protocol (``adaptive-sync`` / ``linear-consensus``) and the resilient
controller, from the scenario's topology, lags and gains:
- the empirical delay margins by simulation (constant and sinusoidal delays), first,
  because every certificate is measured against them, and the exact margin for one
  constant delay on every link (characteristic roots, analysis/spectrum.py); the
  sawtooth family (the age of data sampled and held every h: rate 1) is certified by the
  reference without a rate bound, Theorems 1 and 3 need d < 1 and do not apply;
- the reference LMI (analysis/certificates.py) and the seed's printed theorems
  (analysis/seed_theorems.py), for constant delays (d = 0) and for the sinusoid family
  tau(t) = h/2 (1 + sin t) (rate bound d = h/2); a bound above the empirical margin is
  flagged as a finding, never clipped;
- Theorem 1 over a grid of eta; Theorem 2's gamma and the reference L2 gain at ``tau``
  next to the exact gain at that constant delay;
- string stability at ``tau``: frequency-domain peaks and the time-domain peaks of a
  simulation in the prescribed-delay mode.

Gains: ``initial`` (the scenario's; for adaptive-sync the adaptation starts there),
``final`` (the gains a run of the scenario converged to) or ``box`` (every gain between
its initial and final value: the adaptive law's gains never decrease, so a run's gains
stay in that box; the 8 corners are certified with one functional, see closed_loop.py).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..analysis.certificates import (l2_gain_at_constant_delay, largest_certified_delay,
                                     largest_certified_delay_over_vertices, reference_l2_gain, reference_stability)
from ..analysis.closed_loop import GROUPINGS, box_vertices, consensus_closed_loop, resilient_closed_loop
from ..analysis.delay_margin import empirical_delay_margin, fixed_gain_controller, prescribed_variant
from ..analysis.seed_theorems import largest_theorem3_delay, theorem1_condition, theorem2
from ..analysis.spectrum import exact_delay_margin
from ..analysis.string_stability import peak_gains
from ..control.adaptive_sync import AdaptiveSync
from ..control.resilient import ResilientConsensus
from ..core.engine import simulate
from ..core.errors import InputError
from ..core.rng import run_keys
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario

GAIN_CHOICES = ("initial", "final", "box")
ETA_GRID = (0.1, 1.0, 10.0)
SINUSOID = "sinusoid tau(t) = h/2 (1 + sin t), d = h/2"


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
    raise InputError("certificates cover the seed's protocol (adaptive-sync / linear-consensus) and "
                     "resilient-consensus", field="controller.type")


def time_domain_peaks(loaded: LoadedScenario, tau: float, controller: dict | None = None) -> list[float]:
    """max_t |spacing error| of each follower under the scenario's leader, every link delayed tau."""
    variant = prescribed_variant(loaded, {"type": "constant", "value": tau}, keep_leader=True, controller=controller)
    e = np.abs(simulate(build_model(variant), run_keys(0, 1)).spacing_error[:, 0])
    return [float(x) for x in e.max(axis=0)]


def certify_scenario(loaded: LoadedScenario, tau: float = 0.15, horizon: float = 300.0, gains: str = "initial",
                     grouping: str = "single", say: Callable[[str], None] = lambda _: None) -> dict:
    kind, loops, gain_record, simulated_laws = closed_loops(loaded, gains, grouping)
    loop = loops[0]
    result = {"scenario": loaded.scenario.name, "controller": kind, "gains": gain_record, "grouping": grouping,
              "q": loop.q, "m": loop.m, "states": loop.size,
              "delay_free_abscissa": max(lp.delay_free_abscissa() for lp in loops)}
    say(f"{loaded.scenario.name}: {kind} closed loop, {loop.size} states, q = {loop.q}, m = {loop.m}, "
        f"{len(loops)} vertex(es), {gain_record['note']}")
    constant = min(empirical_delay_margin(loaded, "constant", high=2.0, duration=horizon, controller=law)
                   for law in simulated_laws)
    varying = min(empirical_delay_margin(loaded, "sinusoid", high=4.0, duration=horizon, controller=law)
                  for law in simulated_laws)
    sawtooth = min(empirical_delay_margin(loaded, "sawtooth", high=2.0, duration=horizon, controller=law)
                   for law in simulated_laws)
    result["empirical"] = {"constant": constant, "sinusoid_bound": varying, "sawtooth_bound": sawtooth,
                           "horizon": horizon}
    exact = min(exact_delay_margin(lp, high=2.0) for lp in loops)
    result["exact_constant"] = exact
    say(f"  empirical margin: constant {constant:.3f} s, sinusoidal bound {varying:.3f} s, sawtooth (sampled age) "
        f"bound {sawtooth:.3f} s; exact (characteristic "
        f"roots, one constant delay on every link) {exact:.3f} s")

    bounds, matrices = [], {}

    def record(cert, delays: str, empirical: float):
        entry = cert.summary()
        entry.update({"delays": delays, "empirical": empirical,
                      "exceeds_empirical": bool(cert.feasible and cert.value > empirical + 0.01)})
        if delays == "constant":
            entry["exceeds_exact"] = bool(cert.feasible and cert.value > exact + 0.01)
        bounds.append(entry)
        if cert.matrices:
            matrices[f"{cert.condition} / {delays}"] = {
                k: (v.tolist() if isinstance(v, np.ndarray) else [m.tolist() for m in v])
                for k, v in cert.matrices.items()}
        flag = "  ABOVE THE EMPIRICAL MARGIN" if entry["exceeds_empirical"] else ""
        say(f"  {cert.condition:28s} {delays:8s} tau* = {cert.value:.3f} s  [{cert.solver}, {cert.status}, "
            f"margin {cert.margin:.1e}, {cert.solve_time:.1f} s]{flag}")

    high_c, high_v = 2.0, 1.99  # not capped by the empirical margins: a bound above them must show
    search = largest_certified_delay if len(loops) == 1 else largest_certified_delay_over_vertices
    record(search(reference_stability, loops, 0.0, high=high_c), "constant", constant)
    record(search(reference_stability, loops, lambda h: h / 2, high=high_v), "sinusoid", varying)
    record(search(reference_stability, loops, None, high=high_c), "sawtooth", sawtooth)  # rate 1: fast-varying
    if kind == "consensus":
        record(search(theorem1_condition, loops, 0.0, high=high_c), "constant", constant)
        record(search(theorem1_condition, loops, lambda h: h / 2, high=high_v), "sinusoid", varying)
        if len(loops) == 1:  # eta is provably immaterial (seed_theorems.py): shown, not repeated per vertex
            grid = [{"eta": eta, "tau": largest_certified_delay(theorem1_condition, loops, 0.0, high=high_c,
                                                                resolution=0.01, eta=eta).value} for eta in ETA_GRID]
            result["theorem1_eta_grid"] = grid
            say("  theorem 1 over eta: " + ", ".join(f"eta {g['eta']:g}: {g['tau']:.3f} s" for g in grid))
    else:
        record(largest_theorem3_delay(loop, 0.0, high=high_c), "constant", constant)
        record(largest_theorem3_delay(loop, lambda h: h / 2, high=high_v), "sinusoid", varying)
    result["bounds"] = bounds

    if kind == "consensus" and len(loops) == 1:
        result["attenuation"] = _attenuation(loop, tau, constant, say)
        result["string_stability"] = _string_stability(loaded, gain_record, tau, simulated_laws[0], say)
    result["findings"] = _findings(result)
    result["matrices"] = matrices
    return result


def _attenuation(loop, tau: float, margin: float, say) -> dict:
    """Theorem 2's gamma and the reference L2 gain for delays <= tau, next to the exact gain."""
    stable = tau <= margin  # the frequency-domain gain means something only where the loop is stable
    exact = max(l2_gain_at_constant_delay(loop, t) for t in np.linspace(0.0, tau, 4)) if stable else None
    printed, ref = theorem2(loop, tau), reference_l2_gain(loop, tau)
    exact_text = f"exact at constant delays >= {exact:.3f}" if stable else "unstable at this delay (empirical)"
    say(f"  L2 gain w -> x at tau <= {tau:g} s: theorem 2 gamma* = {printed.value:.3g}, reference "
        f"{ref.value:.3f} [{ref.solve_time:.1f} s], {exact_text}")
    return {"tau": tau, "exact_at_constant_delays": exact, "theorem2": printed.summary(), "reference": ref.summary(),
            "theorem2_below_exact": bool(stable and printed.feasible and printed.value < exact)}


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
    for b in result["bounds"]:
        if b.get("exceeds_exact"):
            out.append(f"{b['condition']} (constant delays) certifies {b['value']:.3f} s, above the exact margin "
                       f"{result['exact_constant']:.3f} s: not a valid bound here")
        elif b["exceeds_empirical"]:
            out.append(f"{b['condition']} ({b['delays']} delays) certifies {b['value']:.3f} s, above the "
                       f"empirical margin {b['empirical']:.3f} s: not a valid bound here")
    att = result.get("attenuation")
    if att and att["theorem2_below_exact"]:
        out.append(f"theorem 2 (as printed) gives gamma* = {att['theorem2']['value']:.3g}, below the exact L2 gain "
                   f"{att['exact_at_constant_delays']:.3f} at a constant delay: not a valid bound")
    return out


def _finite(value):
    """JSON has no inf/nan: they are written as null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_certificate_files(result: dict, folder: Path) -> Path:
    """certificate.json and plots/ into ``folder`` (not atomic: for a scratch folder)."""
    from ..report.certificate import write_certificate_plots

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "certificate.json").write_text(json.dumps(_finite(result), indent=2) + "\n")
    write_certificate_plots(result, folder / "plots")
    return folder
