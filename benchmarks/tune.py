"""`platoonlab tune`: the targets of issue 29, measured (results in benchmarks/results/tune.json).

    OMP_NUM_THREADS=1 PYTHONPATH=src .venv/bin/python benchmarks/tune.py [--quick]

1. lpf-trapezoid (8 vehicles, L-P-F, the seed's protocol): delay-margin with string-stable and
   tracking, budget 30 s: the exact margin tuned / built-in, string stability at the nominal
   0.15 s (the grid-free test), the engine at 0.95 / 1.05 x the margin, the verification
   campaign's spacing-error p95 (20 runs per gain set, the scenario's beacon network), and the
   wall time of the whole tune (search, checks, files, report, campaign) against one engine
   run of the scenario in the same process (the reference: tune wall / run wall).
2. cacc-sinusoid with every beacon delayed 0.2 s (``--tau 0.2``, a cacc-sinusoid-style CACC):
   string-stable, tracking and u-max; the string margin tuned / built-in (its exact margin is
   infinite: only feed-forward terms are delayed).
3. The Pareto front of lpf-trapezoid (budget 240 s): its number of points and the wall time.
4. consensus-sinusoid (PLEXE's CONSENSUS, its form depending on the delay) with every beacon
   0.2 s old (``--tau 0.2``): the string margin tuned / built-in.
For the PLEXE cases (cacc, consensus) `platoonlab certify tuned.toml` runs after the tune
(certify_scenario at the same --tau): its wall time and whether it confirms every claim.
5. consensus-pf: on P-F (``topology.type=pf``), where SUMO's gains are string stable at no delay,
   with every link 0.2 s old in the scenario itself (``network.delay.value=0.2``): the campaign
   then runs at the delay the tune is for (the other cases' campaigns run their built-in's
   undelayed network).
``--cases`` picks some of lpf, cacc, front, consensus, consensus-pf (default all but consensus-pf),
``--output`` the results file.
Each tune runs through the library (tune_scenario + write_tune_folder, the code behind the
command) after one warm-up run of the engine, so that Numba's compile is not counted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from platoonlab.run.certify import certify_scenario
from platoonlab.run.certify_cascade import linear_variant
from platoonlab.run.delay_margin import converges
from platoonlab.campaign import make_backend
from platoonlab.scenario.load import load
from platoonlab.core.jsonvalues import finite
from platoonlab.tune.run import tune_scenario, write_tune_folder
from platoonlab.tune.verify import nominal_run


def _tune(name, sets, out, budget, runs, **options):
    loaded = load(name, sets)
    out.mkdir()
    nominal_run(loaded, None)  # warm-up: the engine's compiles (the scenario, the linear prescribed-delay
    converges(loaded, 0.1, "constant", 10.0)  # variant of the margin checks) are not the tune's
    converges(linear_variant(loaded), 0.1, "constant", 10.0)  # (the linear plant of a cascade's check at the cap)
    start = time.perf_counter()
    _, _ = nominal_run(loaded, None)
    reference = time.perf_counter() - start
    start = time.perf_counter()
    result = tune_scenario(loaded, budget=budget, say=print, **options)
    search_and_checks = time.perf_counter() - start
    backend = make_backend(None, None) if runs else None
    try:
        write_tune_folder(result, loaded, out, runs, backend, say=print)
    finally:
        if backend is not None:
            backend.close()
    wall = time.perf_counter() - start
    c = result["claims"]
    row = {"scenario": name, "sets": sets, "budget": budget, "runs": runs, "wall": wall,
           "search_and_checks": search_and_checks, "reference_run": reference, "wall_over_run": wall / reference,
           "trials": len(result["trials"]), "front_points": len(result["front"]), "timing": result["timing"],
           "original": result["original"], "chosen": result["chosen"], "claims": c}
    if "verification" in result:
        row["verification"] = result["verification"]
    if result["family"] in ("cacc", "ploeg", "flatbed", "acc", "plexe-consensus"):  # certify tuned.toml
        start = time.perf_counter()
        cert = certify_scenario(load(str(out / "tuned.toml")), tau=result["nominal_delay"], horizon=200.0)
        row["certify"] = {"wall": time.perf_counter() - start, "findings": cert["findings"],
                          "string_margin": cert["string_margin"]["value"],
                          "string_margin_confirmed": cert["string_margin"]["confirmed"],
                          "sweep": cert["string_margin"]["sweep"],
                          "stable_at_every_delay": cert["internal_stability"]["stable_at_every_delay"],
                          "engine_at_cap": cert["simulation_near_exact"]["converges_below"],
                          "verdict_at_tau": cert["string_stability"]["tau"]["verdict"],
                          "agrees_with_tune": bool(abs(cert["string_margin"]["value"] - c["string_margin"]) <= 1e-3
                                                   and not cert["findings"])}
    return row


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="smaller budgets (a smoke run, not the figures)")
    parser.add_argument("--cases", default="lpf,cacc,front,consensus",
                        help="comma separated: lpf, cacc, front, consensus, consensus-pf")
    parser.add_argument("--output", default="tune.json", help="file name in benchmarks/results/")
    args = parser.parse_args()
    scale = 0.25 if args.quick else 1.0
    cases = set(args.cases.split(","))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "lpf" in cases:
            rows.append(_tune("lpf-trapezoid", [], tmp / "lpf", 30 * scale, 20))
        if "cacc" in cases:
            rows.append(_tune("cacc-sinusoid", [], tmp / "cacc", 30 * scale, 20, tau=0.2,
                              constraints=["string-stable", "tracking", "u-max"]))
        if "front" in cases:
            rows.append(_tune("lpf-trapezoid", [], tmp / "front", 240 * scale, 0, objective="pareto"))
        if "consensus-pf" in cases:  # P-F: not string stable at any delay with SUMO's gains; every link
            # 0.2 s old in the scenario itself, so that the campaign runs at the delay tuned for
            sets = ["topology.type=pf", "network.delay.value=0.2"]
            # no u-max: the engine's history before t = 0 stands still, CONSENSUS's prediction over
            # the age starts 5.6 m off and every candidate's first commands reach the limits
            rows.append(_tune("consensus-sinusoid", sets, tmp / "consensus-pf", 30 * scale, 20,
                              constraints=["string-stable", "tracking"]))
        if "consensus" in cases:
            rows.append(_tune("consensus-sinusoid", [], tmp / "consensus", 30 * scale, 20, tau=0.2,
                              constraints=["string-stable", "tracking", "u-max"]))
    out = Path(__file__).with_name("results") / args.output
    out.write_text(json.dumps(finite({"machine": os.uname().nodename, "cpus": os.cpu_count(),
                                      "python": sys.version.split()[0], "rows": rows}), indent=2) + "\n")
    for r in rows:
        c = r["claims"]
        print(f"{r['scenario']}: wall {r['wall']:.1f} s ({r['wall_over_run']:.0f} x one run of "
              f"{r['reference_run'] * 1e3:.0f} ms), {r['trials']} trials, front {r['front_points']}; margin "
              f"{c['exact_margin']} (was {c['exact_margin_original']}), string margin {c['string_margin']:.3f} s "
              f"(was {r['original'].get('string_margin')}), string stable {c['string_stable_at_nominal']}, "
              f"simulation {c['simulation_agrees']}")
        if "certify" in r:
            k = r["certify"]
            print(f"  certify tuned.toml: {k['wall']:.1f} s, string margin {k['string_margin']:.4f} s confirmed "
                  f"{k['string_margin_confirmed']}, agrees with tune {k['agrees_with_tune']}")
        if "verification" in r:
            v = r["verification"]
            print(f"  campaign p95 spacing error: {v['original']['spacing_error_max_p95']:.4f} m -> "
                  f"{v['tuned']['spacing_error_max_p95']:.4f} m")
    print(f"written: {out}")


if __name__ == "__main__":
    main()
