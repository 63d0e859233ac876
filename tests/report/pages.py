"""One short report page of each kind, built into a folder: a platoon run, a junction, a
DMPC platoon, a sweep, a comparison of three controllers and a manoeuvre (what the browser check opens
and docs/report.md shows)."""

from __future__ import annotations

from pathlib import Path

KINDS = ("platoon", "junction", "dmpc", "sweep", "compare", "manoeuvre")


def build_page(kind: str, root: Path) -> Path:
    """The folder whose report.html is ``kind``'s page (written under ``root``)."""
    from platoonlab.run.pipeline import run_scenario
    from platoonlab.scenario.load import load

    root = Path(root)
    if kind == "platoon":
        return run_scenario(load("lpf-trapezoid", ["simulation.duration=15"]), root / kind)[0]
    if kind == "junction":
        return run_scenario(load("junction-seed-5g", ["simulation.duration=25"]), root / kind)[0]
    if kind == "dmpc":
        return run_scenario(load("dmpc-paper", ["simulation.duration=5"]), root / kind)[0]
    if kind == "sweep":
        from platoonlab.campaign import build_campaign, run_campaign
        from platoonlab.campaign.backends import InlineBackend

        campaign = build_campaign("lpf-trapezoid", ["network.loss.p=0,0.3", "platoon.followers=2,4"], runs=3,
                                  overrides=["network.loss.type=bernoulli", "simulation.duration=30"])
        return run_campaign(campaign, root / kind, InlineBackend()).folder
    if kind == "compare":
        from platoonlab.run.compare import compare

        return compare(load("cacc-sinusoid", ["simulation.duration=10"]), ["cacc", "ploeg", "acc"], root / kind)
    if kind == "manoeuvre":  # a vehicle leaves the middle of the platoon at 5 s, changing lanes
        return run_scenario(load("leave-middle", ["runs=1", "simulation.duration=25"]), root / kind)[0]
    raise ValueError(kind)
