"""The frame level against ns-3 3.44 (benchmarks/ns3_80211p.py): the model on the stored
cases, compared with ns-3's stored figures; ns-3 itself live when the ``ns3`` package is
installed (the ``[ns3]`` extra).

Targets (issue 15): PDR per 50 m bin within 2 points, latency p50 and p99 within 10 %.
A case run shorter than the stored one is compared with the statistical spread of its
bins added (4.5 sigma of the difference of two binomial estimates)."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
STORED = json.loads((BENCH / "results" / "ns3_80211p.json").read_text())
sys.path.insert(0, str(BENCH))
import ns3_80211p as case  # noqa: E402

sys.path.remove(str(BENCH))


def assert_matches(reference: dict, model: dict) -> None:
    for b, ref in reference["pdr_by_bin"].items():
        got = model["pdr_by_bin"][b]
        p = ref["pdr"]
        spread = 4.5 * math.sqrt(max(p * (1 - p), 1e-4) * (1 / ref["beacons"] + 1 / got["beacons"]))
        assert abs(got["pdr"] - p) <= max(0.02, spread), (b, got["pdr"], p)
    # All bins together: a shift of the model that short runs' spreads could hide per bin.
    pooled = [sum(x["pdr"] * x["beacons"] for x in r["pdr_by_bin"].values()) /
              sum(x["beacons"] for x in r["pdr_by_bin"].values()) for r in (reference, model)]
    n = [sum(x["beacons"] for x in r["pdr_by_bin"].values()) for r in (reference, model)]
    p = pooled[0]
    assert abs(pooled[1] - p) <= max(0.005, 4.5 * math.sqrt(p * (1 - p) * (1 / n[0] + 1 / n[1]))), pooled
    for q in ("latency_p50", "latency_p99"):
        assert model[q] == pytest.approx(reference[q], rel=0.10), q


def test_stored_ns3_figures_cover_the_issue_cases():
    assert {"n8-s9", "n50-s9", "n8-s40", "n50-s40"} <= set(STORED["cases"])
    for c in STORED["cases"].values():
        assert c["ns3"]["receptions"] > 1000 and c["ns3"]["pdr_by_bin"]


@pytest.mark.parametrize("key, duration", [("n8-s40", 30.0), ("n50-s9", 4.0), ("n50-s40", 4.0)])
def test_frame_level_matches_the_stored_ns3_figures(key, duration):
    stored = STORED["cases"][key]
    model = case.summary(case.model_case(stored["vehicles"], stored["spacing"], duration, 1))
    assert_matches(stored["ns3"], model)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("ns") is None, reason="ns-3 not installed (the [ns3] extra)")
def test_frame_level_matches_ns3_live():
    ns3 = case.summary(case.ns3_case(8, 40.0, 10.0, seed=3))
    model = case.summary(case.model_case(8, 40.0, 10.0, seed=3))
    assert_matches(ns3, model)
