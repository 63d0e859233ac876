"""The dmpc kind: the distributed MPC platoon of Yan et al. 2020 on its own discrete loop
(control/dmpc/simulate.py), with the paper's delay sequence (34) or a small lossy channel.

Run folder: ``timeseries.parquet`` (run, time, vehicle, position, speed, acceleration, their
errors to the desired trajectory, control = the applied input u, delta_a, mode), metrics
from :mod:`platoonlab.dmpc.metrics` (convergence times, solves, violations, Theorem 2).
"""

from __future__ import annotations

from html import escape
from pathlib import Path

from .contract import Execution, Requirement, ScenarioKind


def _num(value) -> str:
    return "n/a" if value is None else f"{value:.3f}"


class DmpcKind(ScenarioKind):
    name = "dmpc"
    summary = "Yan et al. 2020's distributed MPC platoon on its discrete loop (one replica)"
    commands = frozenset({"run", "validate", "report"})
    required_files = ("metrics.json", "timeseries.parquet", "scenario.toml")

    @property
    def schema(self):
        from ..dmpc.schema import DmpcScenario

        return DmpcScenario

    def requirements(self, scenario) -> list[Requirement]:
        field = "solver"
        if scenario.solver == "fast":
            return [Requirement("daqp", "mpc", field, "the DMPC fast solver")]
        return [Requirement("cvxpy", "mpc", field, "the DMPC cvxpy solver"),
                Requirement("clarabel", "mpc", field, "the DMPC cvxpy solver")]

    def build(self, loaded):
        from ..core.errors import InputError
        from ..dmpc.build import setup_of

        try:
            return setup_of(loaded.scenario)
        except InputError as exc:
            raise exc.located(source=loaded.source) from None

    def execute(self, loaded, progress=None, sink=None) -> Execution:
        from ..dmpc.run import execute_dmpc, table

        sc = loaded.scenario
        steps = int(round(sc.duration / sc.T))
        output = execute_dmpc(loaded, None if progress is None else (lambda k: progress(k, steps)))
        metrics = {"runs": 1, **output.metrics,
                   "rounds_detail": [{"k": int(k), "n_k": int(n), "stale": len(s)} for k, n, s in output.run.rounds]}
        m = output.metrics
        conv = m["convergence_time"]
        summary = [f"{sc.name}: {output.setup.steps} steps, {m['solves']} solves in {output.elapsed:.2f} s",
                   "  converged: position {} s, speed {} s, acceleration {} s; fallbacks {}".format(
                       _num(conv["position"]), _num(conv["speed"]), _num(conv["acceleration"]),
                       sum(m["fallbacks"].values()))]
        manifest = {"horizon": sc.horizon, "steps": output.setup.steps, "solver": sc.solver,
                    "plant": sc.plant.type, "delays": sc.delays.type, "n_vehicles": len(sc.vehicles) + 1}
        sink.write("timeseries", table(output.run))
        return Execution(manifest, metrics, {}, summary, output.elapsed, result=output)

    def write_plots(self, run_dir: Path) -> list[Path]:
        from ..dmpc.plots import write_plots

        return write_plots(run_dir)

    def report_sections(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..report.page import Section, kv_table

        if metrics is None:
            return [Section("Metrics", '<p class="note">No metrics.json in this folder.</p>')]
        shown = {k: v for k, v in metrics.items() if k != "rounds_detail"}
        note = f'<p class="note">{escape(str(len(metrics.get("rounds_detail", []))))} optimization rounds.</p>'
        return [Section("Metrics", note + kv_table(shown))]

    def report_figures(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..dmpc.plots import CAPTIONS
        from ..report.page import Figure

        return [Figure(f"plots/{name}", caption) for name, caption in CAPTIONS.items()
                if (run_dir / "plots" / name).is_file()]


KIND = DmpcKind()
