"""The report's metrics table: string amplification below the floor is n/a, never a warning."""

from platoonlab.report.platoon import _metrics_section


def test_string_amplification_below_the_floor_reads_n_a_and_above_one_warns():
    metrics = {"runs": 1, "settling_band": 0.1, "string_amplification_floor": 0.01,
               "overall": {"string_amplification": 1.5},
               "vehicles": [{"vehicle": 1, "string_amplification": None},
                            {"vehicle": 2, "string_amplification": 1.5}]}
    html = _metrics_section(metrics)
    rows = html.split("<tr")
    v1 = next(r for r in rows if "vehicle 1" in r)
    v2 = next(r for r in rows if "vehicle 2" in r)
    assert '<td class="na"' in v1 and ">n/a</td>" in v1 and "warn" not in v1
    assert '<td class="warn">1.5</td>' in v2
    assert "below 0.01 m" in html
