"""Units and names on the report pages: the junction's metrics with units and meanings, its
vehicles named by model and route (as the scenario file declares them), the platoon's
columns explained and its vehicle model named with the scenario's parameters."""

from __future__ import annotations

import json
import re
import tomllib

import pyarrow.parquet as pq
import pytest

from platoonlab.report.platoon import METRIC_COLUMNS, METRIC_MEANINGS
from platoonlab.run.pipeline import run_scenario
from platoonlab.scenario.load import load


def _rows(html: str, section: str) -> list[list[str]]:
    """The text of each cell of each row of the first table after the <h2>section</h2>."""
    body = html.split(f"<h2>{section}</h2>", 1)[1].split("</table>", 1)[0]
    return [[re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", row, re.S)]
            for row in body.split("<tr")[1:]]


@pytest.fixture(scope="module")
def junction_run(tmp_path_factory):
    folder, _ = run_scenario(load("junction-seed-5g", ["simulation.duration=25"]),
                             tmp_path_factory.mktemp("junction") / "run")
    return folder


def test_junction_metrics_carry_units_and_meanings(junction_run):
    html = (junction_run / "report.html").read_text()
    overall = json.loads((junction_run / "metrics.json").read_text())["overall"]
    rows = {r[0]: r[1:] for r in _rows(html, "Metrics")[1:]}
    gap, _ = rows["min crossing gap"]
    assert gap == f"{overall['min_crossing_gap']:.4g} s"
    energy, meaning = rows["traction energy"]
    assert energy.endswith(" kJ") and float(energy.split()[0]) == pytest.approx(overall["energy"] / 1000, rel=1e-3)
    assert "max(0" in meaning  # the formula is said, not only the name
    assert rows["mean delay"][0].endswith(" s") and rows["conflicts"][0] == str(overall["conflicts"])
    assert all(meaning for _, meaning in rows.values())


def test_junction_vehicles_are_named_by_model_and_route_as_the_scenario_declares(junction_run):
    declared = tomllib.loads((junction_run / "scenario.toml").read_text())["vehicles"]
    assert [v["model"] for v in declared] == ["xc90", "s90", "fh16"]
    table = pq.read_table(junction_run / "vehicles.parquet").to_pylist()
    assert [r["model"] for r in table] == [v["model"] for v in declared]
    rows = _rows((junction_run / "report.html").read_text(), "Vehicles")[1:]
    expected = ["0 Volvo XC90, S straight", "1 Volvo S90, W straight", "2 Volvo FH16, N left"]
    assert [r[0] for r in rows] == expected
    assert [float(r[1]) for r in rows] == [2050.0, 1850.0, 9000.0]  # junction/schema.py MODELS
    figures = json.loads((junction_run / "plots" / "figures.json").read_text())["figures"]
    assert [t["name"] for t in figures[0]["data"]] == expected  # the legends name them too


def test_platoon_columns_are_explained_and_the_vehicle_model_named(tmp_path):
    folder, _ = run_scenario(load("lpf-trapezoid", ["simulation.duration=5"]), tmp_path / "run")
    html = (folder / "report.html").read_text()
    metrics = html.split("<h2>Metrics</h2>", 1)[1].split("<h2>", 1)[0]
    header = _rows(html, "Metrics")[0]
    shown = [k for k, (label, _) in METRIC_COLUMNS.items() if any(h.startswith(label) for h in header)]
    assert len(shown) >= 6 and all(f"<b>{METRIC_COLUMNS[k][0]}</b>: " in metrics for k in shown if k in METRIC_MEANINGS)
    assert "third-order lag model" in metrics and "T = 0.5 s" in metrics  # the built-in's [platoon] lag
    assert "acceleration command [-9, 2.5] m/s²" in metrics and "1-7 the followers" in metrics
