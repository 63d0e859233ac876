"""Largest deviation from SUMO per PLEXE controller and integrator, over the cross-check matrix.

    PYTHONPATH=. .venv/bin/python benchmarks/crosscheck_deviation.py

Runs the scenarios of tests/crosscheck/test_sumo_plexe.py (every leader profile, dt 0.01
and 0.1 s) and prints a markdown table of max |platoonlab - SUMO| per quantity.
"""

from tests.crosscheck.test_sumo_plexe import LEADERS, compare, scenario


def main() -> None:
    worst: dict = {}
    for leader in LEADERS:
        for controller in ("acc", "cacc", "ploeg", "flatbed", "consensus"):
            for integrator in ("plexe-euler", "plexe-ballistic"):
                for dt in (0.01, 0.1):
                    deviation, _ = compare(scenario(controller, integrator, dt, leader))
                    row = worst.setdefault((controller, integrator), {})
                    for name, value in deviation.items():
                        row[name] = max(row.get(name, 0.0), value)
    print("| controller | integrator | max dx [m] | max dv [m/s] | max da [m/s^2] |")
    print("|---|---|---:|---:|---:|")
    for (controller, integrator), v in worst.items():
        print(f"| {controller} | {integrator} | {v['position']:.1e} | {v['speed']:.1e} | {v['acceleration']:.1e} |")


if __name__ == "__main__":
    main()
