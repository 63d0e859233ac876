"""Plots of a certificate (certificate.json of `platoonlab certify`), and its report section.

- ``bounds.png``: every condition's certified delay next to the empirical margins, for
  constant and sinusoidal delays (a bound above the empirical or exact margin drawn in red);
- ``eta_grid.png``: Theorem 1's tau* over eta;
- ``string_stability.png``: spacing-error peak gains (frequency domain) and the simulated
  peak errors along the platoon.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from .style import DPI, FIGSIZE, load_matplotlib


def _figure(height=FIGSIZE[1]):
    load_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(FIGSIZE[0], height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _rows(result: dict) -> list[dict]:
    return list(result["bounds"]) + [b for b in result.get("printed_conditions", []) if "delays" in b]


def _bounds_plot(result: dict, path: Path) -> Path:
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    rows = _rows(result)
    labels = [f"{b['condition']}\n{b['delays']}" for b in rows]
    y = np.arange(len(rows))
    colours = ["tab:red" if b["exceeds_exact"] or b.get("exceeds_empirical") or not b["sound"]
               else ("tab:blue" if b["accepted"] else "tab:gray") for b in rows]
    bars = ax.barh(y, [b["value"] or 0.0 for b in rows], color=colours, height=0.6)
    for bar, b in zip(bars, rows):  # a bound that stopped at the search's ceiling is at least that: a cap
        if b.get("search_cap") is not None:
            bar.set_hatch("//")
            ax.annotate(f"≥ {b['search_cap']:g} s (search cap)", (bar.get_width(), bar.get_y() + bar.get_height() / 2),
                        xytext=(-4, 0), textcoords="offset points", ha="right", va="center", fontsize=7, color="white")
    exact = result.get("exact", {})
    if exact.get("constant", {}).get("value") is not None and np.isfinite(exact["constant"]["value"]):
        ax.axvline(exact["constant"]["value"], color="tab:green", ls="-", lw=1.2,
                   label=f"exact, constant {exact['constant']['value']:.3f} s")
    if exact.get("sampled", {}).get("value") is not None:
        at_least = "≥ " if exact["sampled"].get("at_least") else ""
        ax.axvline(exact["sampled"]["value"], color="tab:purple", ls="-.", lw=1.2,
                   label=f"exact, t mod h {at_least}{exact['sampled']['value']:.3f} s")
    delay = result.get("scenario_delay")
    if delay and delay.get("value") is not None:
        ax.axvline(delay["value"], color="tab:orange", ls="-", lw=2.0, label=f"this scenario's delay {delay['value']:.3f} s")
    emp = result.get("empirical")
    if emp:
        ax.axvline(emp["constant"], color="k", ls="--", lw=1.0, label=f"empirical, constant {emp['constant']:.3f} s")
        ax.axvline(emp["sinusoid_bound"], color="k", ls=":", lw=1.0,
                   label=f"empirical, sinusoid bound {emp['sinusoid_bound']:.3f} s")
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("delay bound tau* [s]")
    ax.set_title(f"{result['scenario']}: delay bounds (blue: certificate; red: not sound or above the exact margin)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    return path


def _eta_plot(result: dict, path: Path) -> Path:
    fig = _figure(3.5)
    ax = fig.add_subplot(1, 1, 1)
    grid = _eta_grid(result)
    ax.semilogx([g["eta"] for g in grid], [g["tau"] for g in grid], "o-", label="theorem 1 (as transcribed)")
    ax.axhline(result["exact_constant"], color="tab:green", lw=1, label="exact margin, constant")
    ax.set_xlabel("eta")
    ax.set_ylabel("tau* [s]")
    ax.set_title("Theorem 1 over eta (as transcribed, not sound; eta cancels out)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def _string_plot(result: dict, path: Path) -> Path:
    s = result["string_stability"]
    fig = _figure()
    ax = fig.add_subplot(1, 2, 1)
    idx = np.arange(1, len(s["peak_spacing_error_gain"]) + 1)
    ax.plot(idx, s["peak_spacing_error_gain"], "o-")
    ax.set_xlabel("follower i")
    ax.set_ylabel("sup_w |E_i(jw) / X_0(jw)|")
    ax.set_title(f"frequency domain, tau = {s['tau']:g} s")
    bx = fig.add_subplot(1, 2, 2)
    bx.plot(idx, s["time_domain_peak_error"], "s-", color="tab:orange")
    bx.set_xlabel("follower i")
    bx.set_ylabel("max_t |e_i| [m]")
    bx.set_title("simulation, scenario's leader")
    fig.tight_layout()
    fig.savefig(path)
    return path


def _string_assessed(result: dict) -> bool:
    """String stability was computed (not when the loop is unstable at the asked delay)."""
    return "peak_spacing_error_gain" in (result.get("string_stability") or {})


def _eta_grid(result: dict):
    return next((b["eta_grid"] for b in result.get("printed_conditions", []) if "eta_grid" in b), None)


def write_certificate_plots(result: dict, folder: Path) -> list[Path]:
    if result.get("loop") == "cascade":  # a PLEXE loop
        from .certificate_cascade import write_cascade_plots

        return write_cascade_plots(result, folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [_bounds_plot(result, folder / "bounds.png")]
    if _eta_grid(result):
        paths.append(_eta_plot(result, folder / "eta_grid.png"))
    if _string_assessed(result):
        paths.append(_string_plot(result, folder / "string_stability.png"))
    return paths


def _fmt(value, spec: str) -> str:
    """certificate.json holds null where a value is infinite (e.g. the margin of a failed solve)."""
    return "—" if value is None else format(value, spec)


def _sampled(sampled: dict) -> str:
    value = sampled.get("value")
    if value is None:
        return "none"
    return f"≥ {value:g} s (stable to the scan's end)" if sampled.get("at_least") else f"{value:.4f} s"


def _bound(b: dict) -> str:
    if b.get("search_cap") is not None:
        return f"≥ {b['search_cap']:g} (search cap)"
    return _fmt(b["value"], ".4f")


def certificate_section(result: dict, plots_prefix: str | None = None) -> str:
    """HTML: the bounds table (sound conditions, then the printed ones if computed), the findings, the plots."""
    if result.get("loop") == "cascade":
        from .certificate_cascade import cascade_section

        return cascade_section(result, plots_prefix)
    rows_ = _rows(result)
    above = any(b["exceeds_exact"] for b in rows_)

    def row(b):
        flag = f"<td>{'ABOVE' if b['exceeds_exact'] else ''}</td>" if above else ""
        return (f"<tr><td>{html.escape(b['condition'])}</td><td>{b['delays']}</td><td>{html.escape(_bound(b))}</td>"
                f"<td>{_fmt(b['exact_of_class'], '.4f') if b['exact_of_class'] is not None else 'none'}</td>"
                f"<td>{_fmt(b['ratio'], '.2f')}</td>"
                f"<td>{'yes' if b['sound'] else 'no'}</td><td>{'yes' if b['accepted'] else 'no'}</td>"
                f"<td>{html.escape(b['solver'])}</td><td>{_fmt(b['margin'], '.1e')}</td><td>{b['solve_time']:.1f}</td>"
                f"{flag}</tr>")
    rows = "".join(row(b) for b in rows_)
    exact = result.get("exact", {})
    col = result.get("collocation", {})
    constant = result.get("exact_constant")
    margin = "none (stable at every constant delay)" if constant is None else f"{constant:.4f} s"
    out = ["<h2>Delay certificates</h2>",
           f"<p>{html.escape(result['controller'])} closed loop, {result['states']} states, "
           f"{result['q']} delay term(s) on leader links (q) and {result['m']} on neighbour links (m), "
           f"{html.escape(result['gains']['note'])}, grouping {result['grouping']}; "
           f"exact margin for one constant delay on every link {margin} "
           f"({html.escape(exact.get('constant', {}).get('method', ''))}), for t mod h "
           f"{_sampled(exact.get('sampled', {}))}; collocation cross-check with M = "
           f"{col.get('M', '—')}.</p>"]
    delay = result.get("scenario_delay")
    if delay and delay.get("value") is not None:
        stable = constant is None or delay["value"] < constant
        out.append(f"<p>This scenario's delay: {delay['value']:.4f} s ({html.escape(delay['how'])}): the loop is "
                   + ("stable there (one constant delay on every link)." if stable
                      else "<strong>unstable</strong> there, above its exact margin.") + "</p>")
    out += ["<table><tr><th>condition</th><th>delays</th><th>tau* [s]</th><th>exact of class [s]</th><th>ratio</th>"
            "<th>sound</th><th>accepted</th><th>solver</th><th title='largest eigenvalue of the LMIs recomputed at "
            "the solution; below 0: they hold'>LMI check</th><th>solve [s]</th>"
            + ("<th>above exact</th>" if above else "") + "</tr>" + rows + "</table>",
            '<p class="note">tau*: the largest delay bound the condition certifies; "≥ x (search cap)": the '
            "search stopped at its ceiling x with the LMIs still holding (no exact margin to bracket it), so the "
            "true bound is at least x. LMI check: the largest eigenvalue of the LMIs recomputed with numpy at the "
            "solver's matrices (below 0: they hold, e.g. -2.3e+00). ratio: tau* over the exact margin of a "
            "member of its class.</p>",
            "<p>" + "<br>".join(f"{html.escape(b['condition'])}: {html.escape(b['why'])}"
                               for b in {b['condition']: b for b in rows_}.values()) + "</p>"]
    att = result.get("attenuation")
    if att:
        exact_gain = att["exact_at_constant_delays"]
        text = "unstable at this delay" if exact_gain is None else f"{exact_gain:.3f} (exact, constant delays)"
        if att.get("reference"):
            ref = att["reference"]["value"]
            text += "; reference bound " + ("not certified" if ref is None or not att["reference"]["accepted"]
                                            else f"{ref:.3f}")
        if att.get("theorem2"):
            text += f"; theorem 2 as transcribed (not sound) gamma* = {att['theorem2']['value']:.3g}"
        out.append(f"<p>L2 gain w &rarr; x for delays &le; {att['tau']:g} s: {text}.</p>")
    string = result.get("string_stability") or {}
    if string.get("unstable"):
        out.append(f"<p>String stability at {string['tau']:g} s: not assessed, the loop itself is unstable at "
                   f"that delay (exact margin {_fmt(string.get('exact_margin'), '.4f')} s).</p>")
    if result.get("findings"):
        out.append("<ul>" + "".join(f"<li>{html.escape(f)}</li>" for f in result["findings"]) + "</ul>")
    if plots_prefix is not None:
        names = ["bounds"] + (["eta_grid"] if _eta_grid(result) else []) + (
            ["string_stability"] if _string_assessed(result) else [])
        for name in names:
            out.append(f'<img src="{plots_prefix}/{name}.png" alt="{name}">')
    return "\n".join(out)
