"""The manoeuvre kind: a platoon that changes during the run (docs/manoeuvres.md).

Run folder: ``timeseries.parquet`` (run, time, vehicle, position, speed, acceleration,
control, y, phase, pred, lead), metrics.json (per manoeuvre: runs completed, aborted,
collision runs, durations, messages, minimum gap, peak deceleration and jerk, the
others' spacing error, the settle time), run 0's lane-by-lane bird's-eye view drawn by the
page from ``plots/figures.json`` (``plots/manoeuvre-lanes.png`` with ``--static``).
"""

from __future__ import annotations

import time
from html import escape
from pathlib import Path

import numpy as np

from ..core.timegrid import TimeGrid
from ..kinds.contract import Execution, ScenarioKind

PNG = "manoeuvre-lanes.png"
CAPTION = ("Run 0, lane by lane: each vehicle's position relative to the platoon leader's where its centre is in "
           "that lane, and the lateral positions (dotted: the manoeuvre starts; dashed: every vehicle's supervisor idle again).")


def setup_of(sc):
    """The loop's :class:`~platoonlab.manoeuvres.setup.Setup` of a validated scenario (InputError naming the field)."""
    from ..core.errors import InputError
    from .lanes import Road
    from .setup import Defenses, ForgedMessages, Laws, Manoeuvre, Setup, Timeouts

    sim, p, veh = sc.simulation, sc.platoon, sc.vehicle
    n_p = p.vehicles
    gap = sc.controller.spacing + veh.length
    # Platoon 0, then the further platoons (each a chain from its leader), then the others.
    position, lane, speed = [-np.arange(n_p) * gap], [np.full(n_p, p.lane)], [np.full(n_p, p.speed)]
    pred, lead = [np.arange(n_p) - 1], [np.zeros(n_p, np.int64)]
    first = n_p
    for q, rp in enumerate(sc.platoons):
        if rp.lane >= sc.road.lanes:
            raise InputError(f"lane {rp.lane} is not on a road of {sc.road.lanes} lanes", field=f"platoons[{q}].lane")
        m = rp.vehicles
        position.append(rp.position - np.arange(m) * gap)
        lane.append(np.full(m, rp.lane))
        speed.append(np.full(m, rp.speed))
        pred.append(np.concatenate([[-1], first + np.arange(m - 1)]))
        lead.append(np.full(m, first, np.int64))
        first += m
    n_o = len(sc.others)
    position = np.concatenate(position + [np.array([o.position for o in sc.others], float)])
    n = position.size
    lane = np.concatenate(lane + [np.array([o.lane for o in sc.others], np.int64)]).astype(np.int64)
    for q, o in enumerate(sc.others):
        if o.lane >= sc.road.lanes:
            raise InputError(f"lane {o.lane} is not on a road of {sc.road.lanes} lanes", field=f"others[{q}].lane")
    if p.lane >= sc.road.lanes:
        raise InputError(f"lane {p.lane} is not on a road of {sc.road.lanes} lanes", field="platoon.lane")
    speed = np.concatenate(speed + [np.array([o.speed for o in sc.others], float)])
    pred = np.concatenate(pred + [np.full(n_o, -1)]).astype(np.int64)
    lead = np.concatenate(lead + [np.full(n_o, -1)]).astype(np.int64)
    dt = sim.dt
    # The platoon kind's grid checks: whole steps, a record period within the run (a period of
    # 2**63 s overflowed the recorded times' array).
    grid = TimeGrid.build(dt, sim.duration, sim.record_period)
    steps, every = grid.n_steps, grid.record_every
    c = sc.controller
    return Setup(
        dt=dt, duration=steps * dt, position=position, speed=speed, lane=lane, pred0=pred, lead0=lead,
        cruise=speed.copy(), length=np.full(n, veh.length), lag=np.full(n, veh.lag), u_min=np.full(n, veh.u_min),
        u_max=np.full(n, veh.u_max), leader_speed=np.full(steps + 1, p.speed), leader_accel=np.zeros(steps + 1),
        loss=sc.network.loss, latency=sc.network.latency, beacon_period=sc.network.period,
        manoeuvres=tuple(Manoeuvre(m.type, m.at, m.vehicle, leader=m.vehicle if m.type == "lane-change" else 0,
                                               behind=m.behind, lane=m.lane) for m in sc.manoeuvres),
        road=Road(**sc.road.model_dump()), laws=Laws(spacing=c.spacing, c1=c.c1, xi=c.xi, omega_n=c.omega_n,
                                                    approach_extra_speed=c.approach_extra_speed,
                                                    join_distance=c.join_distance),
        timeouts=Timeouts(**sc.timeouts.model_dump()), record_every=every,
        attacks=tuple(ForgedMessages(a.type, a.sender, a.to, a.start, a.stop) for a in sc.attacks),
        defenses=Defenses(**sc.defenses.model_dump()), max_members=p.max_vehicles or 0)


def summary_of(metrics_q: dict, runs: int) -> dict:
    """One manoeuvre's metrics over the runs (metrics.manoeuvre_metrics' arrays) for metrics.json."""
    ok = metrics_q["success"]
    d = metrics_q["duration"][ok]
    settle = metrics_q["settle_time"]

    def stat(x, f):
        return None if x.size == 0 or np.all(np.isnan(x)) else float(f(x))

    return {
        "runs": runs, "completed": int(ok.sum()), "collision_runs": int((metrics_q["collisions"] > 0).sum()),
        "duration_mean": stat(d, np.mean), "duration_max": stat(d, np.max),
        "messages_mean": float(np.mean(metrics_q["messages"])), "min_gap": float(np.min(metrics_q["min_gap"])),
        "peak_decel": float(np.max(metrics_q["peak_decel"])), "peak_jerk": float(np.max(metrics_q["peak_jerk"])),
        "others_spacing_error": float(np.max(metrics_q["others_spacing_error"])),
        "settle_time_max": None if np.any(np.isnan(settle)) else float(np.max(settle)),
        "settled_runs": int(np.sum(~np.isnan(settle))),
    }


def detection_summary(result) -> dict:
    """The detector of forged manoeuvre messages over the runs (docs/manoeuvres.md, "Detecting
    forged manoeuvre messages"), for metrics.json's attack section."""
    dt = result.setup.dt
    found = result.first_detected >= 0
    isolated = result.isolated.any(axis=1)  # (B, N): some vehicle isolates identity j
    return {"detected_runs": int(found.sum()),
            "first_detected_max": float(result.first_detected[found].max() * dt) if found.any() else None,
            "alarms_mean": float(result.alarms.mean()), "false_alarms": int(result.false_alarms.sum()),
            "discarded_mean": float(result.discarded.mean()),
            "isolated_runs": {str(j): int(isolated[:, j].sum()) for j in np.flatnonzero(isolated.any(axis=0))}}


def timeseries_table(result, first_run: int):
    import pyarrow as pa

    R, B, N = result.y.shape
    shape = (R, B, N)
    run = np.broadcast_to((first_run + np.arange(B))[None, :, None], shape)
    t = np.broadcast_to(result.time[:, None, None], shape)
    veh = np.broadcast_to(np.arange(N)[None, None, :], shape)
    cols = {"run": run, "time": t, "vehicle": veh, "position": result.states[..., 0], "speed": result.states[..., 1],
            "acceleration": result.states[..., 2], "control": result.states[..., 3], "y": result.y,
            "phase": result.phase, "pred": result.pred, "lead": result.lead}
    # Run-major rows, like the other kinds' tables.
    return pa.table({k: np.ascontiguousarray(np.moveaxis(v, 1, 0)).ravel() for k, v in cols.items()})


class ManoeuvreKind(ScenarioKind):
    name = "manoeuvre"
    summary = ("a CACC platoon on a road with lanes that vehicles join, leave or split, that merges or changes lane, "
               "over the beacon channel")
    commands = frozenset({"run", "validate", "report"})
    required_files = ("metrics.json", "timeseries.parquet", "scenario.toml")

    @property
    def schema(self):
        from ..scenario.manoeuvre import ManoeuvreScenario

        return ManoeuvreScenario

    def requirements(self, scenario) -> list:
        from ..kinds.contract import SUMO_BACKEND

        return list(SUMO_BACKEND) if scenario.backend.type == "sumo" else []

    def vehicle_count(self, scenario) -> int:
        return scenario.platoon.vehicles + len(scenario.others)

    def build(self, loaded):
        from ..core.errors import InputError

        try:
            setup = setup_of(loaded.scenario)
            setup.validate()
            backend = loaded.scenario.backend
            if backend.type == "sumo" and (backend.net is not None or backend.route):
                raise InputError("a manoeuvre runs in SUMO on the generated straight road of [road]'s lanes only",
                                 field="backend.net" if backend.net is not None else "backend.route")
            if backend.type == "sumo" and backend.depart_offset is not None and (
                    backend.depart_offset + setup.position.min() - setup.length.max() < 0.0):
                raise InputError(f"{backend.depart_offset} m puts vehicles before the road's start: at least "
                                 f"{setup.length.max() - setup.position.min():g} m", field="backend.depart_offset")
            return setup
        except InputError as exc:
            raise exc.located(source=loaded.source) from None

    def execute(self, loaded, progress=None, sink=None, runs: range | None = None) -> Execution:
        from ..core.rng import run_keys
        from .loop import simulate
        from .metrics import manoeuvre_metrics

        setup = self.build(loaded)
        sc = loaded.scenario
        runs = range(sc.runs) if runs is None else runs
        keys = run_keys(sc.seed, runs.stop)[runs.start:runs.stop]
        start = time.perf_counter()
        cosim = _in_sumo(setup, keys, sc.backend) if sc.backend.type == "sumo" else None
        result = simulate(setup, keys) if cosim is None else cosim[0]
        elapsed = time.perf_counter() - start
        per = manoeuvre_metrics(result)
        metrics = {"runs": len(keys), "collision_runs": int((result.collisions > 0).sum()),
                   "min_gap": float(result.min_gap.min()),
                   "manoeuvres": [{"type": m.kind, "vehicle": m.vehicle, "at": m.at, **summary_of(q, len(keys))}
                                  for m, q in zip(setup.manoeuvres, per)]}
        if setup.attacks:  # the protocol's checks and the detector against forged manoeuvre messages
            seen = result.first_rejected >= 0
            metrics["attacks"] = {"types": [x.kind for x in setup.attacks], "checks": setup.defenses.checks,
                                  "rejected_runs": int(seen.sum()), "rejected_mean": float(result.rejected.mean()),
                                  "first_rejected_max": float(result.first_rejected[seen].max() * setup.dt)
                                  if seen.any() else None, **detection_summary(result)}
        if cosim is not None:
            metrics["sumo"] = cosim[1]
        if sink is not None and sink.accepts("timeseries"):
            sink.write("timeseries", timeseries_table(result, runs.start))
        first = metrics["manoeuvres"][0]
        summary = [f"{sc.name}: {len(keys)} run{'s' if len(keys) > 1 else ''} in {elapsed:.2f} s",
                   f"  {first['type']} of vehicle {first['vehicle']}: completed in {first['completed']}/{len(keys)}, "
                   f"collision runs {metrics['collision_runs']}, min gap {metrics['min_gap']:.2f} m"]
        if setup.attacks:
            a = metrics["attacks"]
            isolated = ", ".join(f"vehicle {j} in {r} runs" for j, r in a["isolated_runs"].items()) or "nobody"
            summary.append(f"  forged messages refused in {a['rejected_runs']}/{len(keys)} runs, detected in "
                           f"{a['detected_runs']}/{len(keys)} (false alarms {a['false_alarms']}); isolated: {isolated}")
        manifest = {"manoeuvres": [m.kind for m in setup.manoeuvres], "n_vehicles": setup.n,
                    "backend": sc.backend.type}
        extra_dirs, keep = {}, []
        if cosim is not None:
            v = metrics["sumo"]
            summary.append(f"  SUMO moved the vehicles: {v['sumo_collision_runs']} collision runs in SUMO's check; "
                           f"beside the native loop on SUMO's update: max |position| difference "
                           f"{v['position_max']:.2g} m, lateral {v['lateral_max']:.2f} m")
            manifest["vehicle_update"] = "sumo"
            extra_dirs, keep = {"sumo": cosim[2].path}, [cosim[2]]
        per_run = {f"{k}": np.asarray(v, float) for k, v in per[0].items()}
        return Execution(manifest, metrics, {}, summary, elapsed, result=result, per_run=per_run,
                         extra_dirs=extra_dirs, keep=keep)

    def write_plots(self, run_dir: Path, static: bool = False, interactive: bool = True) -> list[Path]:
        from ..report.manoeuvres import write_lane_plots

        return write_lane_plots(Path(run_dir), PNG, CAPTION, static=static, interactive=interactive)

    def report_sections(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..report.page import Section, fmt_number

        if metrics is None:
            return [Section("Metrics", '<p class="note">No metrics.json in this folder.</p>')]
        rows = metrics.get("manoeuvres") or []
        names = [k for k in (rows[0] if rows else {}) if k not in ("type",)]
        head = "".join(f"<th>{escape(k.replace('_', ' '))}</th>" for k in names)
        body = "".join("<tr><td class='row'>" + escape(str(r.get("type"))) + "</td>" + "".join(
            f"<td>{'—' if r.get(k) is None else escape(fmt_number(r[k]))}</td>" for k in names) + "</tr>" for r in rows)
        note = (f'<p class="note">Over {escape(str(metrics.get("runs")))} run(s); durations [s] from the start to the '
                f'protocol\'s end; gaps [m]; the settle time [s] until every member is within 0.1 m of its spacing.</p>')
        sections = [Section("Manoeuvres", note + f"<table class='metrics'><tr><th class='row'>manoeuvre</th>{head}</tr>"
                                                 f"{body}</table>")]
        attacks = metrics.get("attacks")
        if attacks:
            sections.append(attack_section(attacks, metrics.get("runs")))
        sumo = metrics.get("sumo")
        if sumo:  # SUMO moved the vehicles: how far from the same runs natively on SUMO's update
            rows = [("largest position difference [m]", sumo["position_max"]),
                    ("largest speed difference [m/s]", sumo["speed_max"]),
                    ("largest lateral difference [m] (eq. 5 bound)", f"{fmt_number(sumo['lateral_max'])} "
                                                                      f"({fmt_number(sumo['lateral_bound'])})"),
                    ("recorded instants with another lane in SUMO", sumo["lane_mismatches"]),
                    ("same phases and formations", sumo["decisions_agree"]),
                    ("collision runs in SUMO's own check", sumo["sumo_collision_runs"])]
            body = "".join(f"<tr><td class='row'>{escape(k)}</td><td>{escape(v if isinstance(v, str) else fmt_number(v))}"
                           f"</td></tr>" for k, v in rows)
            sections.append(Section("SUMO co-simulation", '<p class="note">SUMO moved the vehicles (docs/manoeuvres.md, '
                                    '"SUMO co-simulation"); the same runs natively on SUMO\'s vehicle update beside '
                                    f"them.</p><table class='metrics'>{body}</table>"))
        return sections

    def report_figures(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..report.manoeuvres import lane_figures

        return lane_figures(Path(run_dir), PNG, CAPTION)


def attack_section(attacks: dict, runs):
    """The forged messages' table: what the protocol's checks refused beside what the detector found."""
    from ..report.page import Section, fmt_number

    def when(x):
        return "—" if x is None else f"{fmt_number(x)} s"

    isolated = ", ".join(f"vehicle {j} in {r} run(s)" for j, r in attacks.get("isolated_runs", {}).items()) or "nobody"
    rows = [("forged messages", ", ".join(attacks["types"])),
            ("checks and detector", "on" if attacks["checks"] else "off"),
            ("runs with a message refused by a check", f"{attacks['rejected_runs']}/{runs}"),
            ("refused per run (mean)", fmt_number(attacks["rejected_mean"])),
            ("latest first refusal", when(attacks["first_rejected_max"]))]
    if "detected_runs" in attacks:  # run folders written before the detector have none
        rows += [
            ("runs with a forged message detected", f"{attacks['detected_runs']}/{runs}"),
            ("latest first detection", when(attacks["first_detected_max"])),
            ("alarms per run (mean)", fmt_number(attacks["alarms_mean"])),
            ("false alarms (all runs)", fmt_number(attacks["false_alarms"])),
            ("isolated identities", isolated),
            ("messages discarded from isolated identities per run (mean)", fmt_number(attacks["discarded_mean"]))]
    body = "".join(f"<tr><td class='row'>{escape(k)}</td><td>{escape(str(v))}</td></tr>" for k, v in rows)
    return Section("Forged manoeuvre messages", '<p class="note">The protocol\'s checks and the collaborative '
                   'detector (docs/manoeuvres.md, "Attacks on manoeuvres", "Detecting forged manoeuvre messages").</p>'
                   f"<table class='metrics'>{body}</table>")


def _in_sumo(setup, keys, backend):
    """The runs co-simulated with SUMO (one SUMO instance each), SUMO's files in a scratch
    folder, and their deviations from the same runs natively on SUMO's vehicle update."""
    from ..run.folders import ScratchDir
    from .loop import simulate
    from .sumo import cosimulate, sumo_update
    from .sumo_compare import deviations

    tmp = ScratchDir("cosim")
    cosim = cosimulate(setup, keys, tmp.path, backend.depart_offset)
    return cosim.result, deviations(cosim, simulate(setup, keys, plant=sumo_update(setup))), tmp


KIND = ManoeuvreKind()
