"""The tune page: the Pareto front, |G(jw)| and the time responses before and after, the checks
and the verification campaign's summary, on the project's page shell (report/page.py)."""

from __future__ import annotations

import math
from html import escape
from pathlib import Path

import numpy as np

from ..report.page import Figure, Section, fmt_number, kv_table, render_page, write_text_atomically


def _plots(result: dict, loaded, folder: Path) -> list[Figure]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..scenario.build import build_model
    from ..analysis.cascade import STRING_FIRST, _gain
    from .families import family_of
    from .verify import nominal_run

    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    figures = []
    trials = [t for t in result["trials"] if t["feasible"] and t["peak"] is not None and math.isfinite(t["peak"])]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    if trials:
        ax.scatter([t["delay"] for t in trials], [t["peak"] for t in trials], s=6, c="#bbbbbb", label="feasible trials")
    front = result["front"]
    if front:
        ax.plot([t["delay"] for t in front], [t["peak"] for t in front], "o-", ms=4, c="#2c6fbb",
                label=f"Pareto front ({len(front)} points)")
    for who, style in (("original", "s"), ("chosen", "*")):
        t = result[who]
        if math.isfinite(t["peak"]):
            ax.plot([t["delay"]], [t["peak"]], style, ms=11, label=who)
    ax.set_xlabel("delay objective [s]")
    ax.set_ylabel(f"string amplification sup |G| at {result['nominal_delay']:g} s")
    ax.axhline(1.0, color="k", lw=0.6, ls=":")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(plots / "pareto.png", dpi=110)
    plt.close(fig)
    figures.append(Figure("plots/pareto.png", "Every feasible trial, the Pareto front (larger delay, smaller "
                                              "amplification), the scenario's and the chosen gains."))

    model = build_model(loaded)
    family = family_of(loaded, model)
    omega = np.logspace(-2, 1.5, 800)
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for who, ls in (("original", "--"), ("chosen", "-")):
        form = family.form(result[who]["values"])
        if result[who]["margin"] > result["nominal_delay"]:
            for group in form.distinct_followers(STRING_FIRST):
                g = _gain(*form.polynomials(group[0], result["nominal_delay"]), result["nominal_delay"], omega)
                ax.semilogx(omega, g, ls, label=f"{who}, followers {group[0]}..{group[-1]}")
    ax.axhline(1.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("w [rad/s]")
    ax.set_ylabel("|G_i(jw)|")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(plots / "string_gain.png", dpi=110)
    plt.close(fig)
    figures.append(Figure("plots/string_gain.png", f"Spacing-error propagation |G_i(jw)| at the nominal delay "
                                                   f"{result['nominal_delay']:g} s, before (dashed) and after."))

    fig, axes = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True)
    for ax, who, values in ((axes[0], "original", None), (axes[1], "tuned", result["chosen"]["values"])):
        res, _ = nominal_run(loaded, values)
        e = res.spacing_error[:, 0]
        for i in range(e.shape[1]):
            ax.plot(res.time, e[:, i], lw=0.8)
        ax.set_ylabel(f"{who}\nspacing error [m]")
    axes[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(plots / "responses.png", dpi=110)
    plt.close(fig)
    figures.append(Figure("plots/responses.png", "The scenario (its leader, network and limits), one run, with "
                                                 "the original and the tuned gains: every follower's spacing error."))
    return figures


def _row(name: str, original, chosen) -> str:
    return f"<tr><th>{escape(name)}</th><td>{fmt_number(original)}</td><td>{fmt_number(chosen)}</td></tr>"


def write_tune_report(result: dict, loaded, folder: Path) -> Path:
    folder = Path(folder)
    figures = _plots(result, loaded, folder)
    o, c, claims = result["original"], result["chosen"], result["claims"]
    rows = [_row(k, o["values"].get(k), c["values"].get(k)) for k in c["values"]]
    rows += [_row("exact delay margin tau* [s]", o["margin"], c["margin"]),
             _row("delay objective [s]", o["delay"], c["delay"]),
             _row(f"string amplification at {result['nominal_delay']:g} s", o["peak"], c["peak"]),
             _row("tracking: E_1 peak per 1 m/s^2 leader step [m]", o["tracking"], c["tracking"])]
    table = "<table class='metrics'><tr><th></th><th>original</th><th>tuned</th></tr>" + "".join(rows) + "</table>"
    checks = kv_table({k: v for k, v in claims.items()})
    sections = [Section("Gains and what they give", table), Section("Claims and their checks", checks)]
    v = result.get("verification")
    if v:
        keys = [k for k in v["original"]]
        body = ("<table class='metrics'><tr><th></th><th>original</th><th>tuned</th></tr>"
                + "".join(_row(k, v["original"][k], v["tuned"][k]) for k in keys) + "</table>"
                + f"<p class='note'>Campaign in <a href='{v['folder']}/report.html'>{v['folder']}/</a> "
                  f"({escape(str(v['backend']))}); tuned no worse (spacing-error p95): {v['tuned_no_worse']}.</p>")
        sections.append(Section("Verification campaign (the scenario's network)", body))
    toml = (folder / "tuned.toml").read_text()
    sections.append(Section("tuned.toml", f"<details><summary>tuned.toml</summary><pre><code>{escape(toml)}"
                                          "</code></pre></details>"))
    manifest = {"kind": "tune", "scenario_name": f"{result['scenario']} — tune",
                "description": f"{result['objective']} over {', '.join(p['key'] for p in result['parameters'])}, "
                               f"constraints {', '.join(result['constraints']) or 'none'}",
                "source": result["source"], "trials": len(result["trials"]),
                "optimizer": result["optimizer"].get("method"), "elapsed_seconds": result["optimizer"].get("wall")}
    return write_text_atomically(folder / "report.html", render_page(folder, manifest, sections, figures))
