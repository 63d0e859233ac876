"""A PLEXE loop's certificate (run/certify_cascade.py): ``string_gain.png`` (sup_i |G_i(jw)| at
--tau and at 0.95 / 1.05 x the string margin) and its report section."""

from __future__ import annotations

import html
from pathlib import Path

from .style import DPI, FIGSIZE, load_matplotlib


def write_cascade_plots(result: dict, folder: Path) -> list[Path]:
    load_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    folder.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=FIGSIZE, dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if result["string_margin"] is None:  # unstable without delay: nothing to draw
        return []
    curves = result["string_stability"]["curves"]
    for tau, gain in curves["delays"].items():
        ax.semilogx(curves["omega"], gain, label=f"tau = {tau} s")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("w [rad/s]")
    ax.set_ylabel("max_i |G_i(jw)|, i >= 2")
    sm = result["string_margin"]
    title = "string unstable without delay" if sm.get("none") else f"string margin {sm['value']:.4f} s"
    ax.set_title(f"{result['scenario']}: string gain, {title}")
    ax.legend()
    fig.tight_layout()
    path = folder / "string_gain.png"
    fig.savefig(path)
    return [path]


def cascade_section(result: dict, plots_prefix: str | None = None) -> str:
    exact = result["exact_constant"]
    margin = "none (stable at every constant delay)" if exact is None else f"{exact:.4f} s"
    routh = result["internal_stability"]
    near = result["simulation_near_exact"]
    sm = result["string_margin"]
    if sm is None:  # unstable without delay
        return "\n".join(["<h2>Delay certificates</h2>", "<p>The loop is <strong>unstable</strong> without delay.</p>"]
                         + [f"<p>{html.escape(f)}</p>" for f in result.get("findings", [])])
    law = (f"PLEXE {html.escape(result['controller'].upper())}" if result.get("law", "plexe") == "plexe"
           else f"The component {html.escape(result['controller'])} (its linear form)")
    out = ["<h2>Delay certificates</h2>",
           f"<p>{law}, a cascade of {result['states'] // 3} followers. "
           f"Exact margin, one constant delay on every link: {margin} (eq. (3)); Routh-Hurwitz on every d_i: "
           f"{'stable' if routh['stable_at_every_delay'] else 'not confirmed'}; the engine with every link "
           f"delayed {near['below']:g} s: {'converges' if near['converges_below'] else 'does not converge'}.</p>"]
    if sm.get("none"):
        out.append(f"<p>String margin: none, the loop is string unstable without delay (grid-free: "
                   f"{html.escape(sm['verdict_at_zero'])}; frequency sweep: peak {sm['sweep_peak_at_zero']:.6f} at "
                   f"{sm['sweep_frequency_at_zero']:.3g} rad/s).</p>")
    else:
        sweep = sm["sweep"]
        out.append(f"<p>String margin (stable and |G_i| &le; 1 up to it, grid-free): {sm['value']:.4f} s"
                   + (" (the search's cap)" if sweep["at_cap"] else "")
                   + f"; frequency sweep: peak {sweep['peak_below']:.6f} at 0.95 tau_c"
                   + ("" if sweep["at_cap"] else f", {sweep['peak_above']:.6f} at 1.05 tau_c") + ".</p>")
    for key in ("tau", "scenario_delay"):
        s = result["string_stability"].get(key)
        if s:
            peak = "" if s["sweep_peak"] is None else f" (sup |G_i| = {s['sweep_peak']:.6f})"
            out.append(f"<p>String stability at {s['tau']:g} s: {html.escape(s['verdict'])}{peak}.</p>")
    out.append(f"<p class=\"note\">{html.escape(result['lmi'])}</p>")
    if result.get("findings"):
        out.append("<ul>" + "".join(f"<li>{html.escape(f)}</li>" for f in result["findings"]) + "</ul>")
    if plots_prefix is not None:
        out.append(f'<img src="{plots_prefix}/string_gain.png" alt="string gain">')
    return "\n".join(out)
