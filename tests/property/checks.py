"""What every command line must do, whatever it was given: exit 0 with meaningful results or
exit 2 with one line, never an internal error, a traceback or a hang; nothing half-written.

Each check returns the list of its faults (empty: the case behaved), so that one failure
message says everything that went wrong.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from platoonlab.run.folders import INDEX

#: [s] a command taking longer has hung (the issue's bound).
HANG = 60.0


def _strict_json(path: Path):
    """The JSON of ``path``; NaN and Infinity (which Python's json writes) are faults."""
    def refuse(constant):
        raise ValueError(f"{path.name} holds {constant}")
    return json.loads(path.read_text(), parse_constant=refuse)


def exit_faults(result, took: float, out: Path | None, before: set[str], folder: Path) -> list[str]:
    """The exit code, stderr and what is left in ``folder`` (which held ``before``)."""
    faults = []
    if took > HANG:
        faults.append(f"took {took:.0f} s (> {HANG:.0f} s: a hang)")
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        faults.append(f"raised {type(result.exception).__name__}: {result.exception}"[:500])
    code = result.exit_code
    if code not in (0, 2):
        faults.append(f"exit code {code}")
    text = result.output + result.stderr
    if "Traceback" in text:
        faults.append("a traceback was printed")
    if code == 2:
        lines = result.stderr.strip().splitlines()
        usage = not result.stdout.strip() and len(lines) == 1 and lines[0].startswith("error: ")
        helped = not lines and "Usage: " in result.stdout  # `platoonlab` alone: its help (typer's no_args_is_help)
        if not usage and not helped and not _certificate_failure(result, out):
            faults.append(f"exit 2 with stderr {result.stderr[-600:]!r} (one 'error: ' line expected)")
        left = {p.relative_to(folder).as_posix() for p in folder.rglob("*")} - before
        kept = {"out"} if _certificate_failure(result, out) else set()
        extra = sorted(p for p in left if p.split("/")[0] not in kept and not _lock_file(p))
        if extra:
            faults.append(f"exit 2 left {extra[:5]}")
    return faults


def _certificate_failure(result, out: Path | None) -> bool:
    """``run --certify`` whose certificate failed: the run folder is kept, the failure said."""
    return "certificate failed:" in result.stderr and out is not None and (out / INDEX).is_file()


def _lock_file(relative: str) -> bool:
    return relative.rsplit("/", 1)[-1].endswith(".platoonlab-lock")


def result_faults(command: str, kind: str, out: Path | None, argv: list[str]) -> list[str]:
    """After exit 0: the folder complete, every metric finite and meaningful."""
    if out is None or command not in ("run", "sweep", "certify", "compare"):
        return []
    if not out.is_dir():
        return [f"exit 0 and no folder {out}"]
    faults = []
    if command in ("run", "certify", "compare"):
        index = _strict_json(out / INDEX)
        missing = [name for name in index["files"] if not (out / name).is_file()]
        if missing:
            faults.append(f"index lists missing files {missing[:5]}")
    try:
        if command == "run":
            metrics = _strict_json(out / "metrics.json")
            manifest = _strict_json(out / "manifest.json")
            check = {"junction": junction_metric_faults, "manoeuvre": manoeuvre_metric_faults}.get(
                kind, platoon_metric_faults)
            faults += check(metrics, manifest)
        elif command == "sweep":
            faults += summary_faults(out / "summary.csv", argv)
        elif command == "certify":
            _strict_json_allowing_infinity(out / "certificate.json")
        elif command == "compare":
            _strict_json(out / "compare.json")
    except (ValueError, KeyError, OSError) as exc:
        faults.append(f"{type(exc).__name__}: {exc}")
    return faults


def _strict_json_allowing_infinity(path: Path):
    """A certificate may say a margin is infinite (stable for every delay); never NaN."""
    def refuse(constant):
        if constant == "NaN":
            raise ValueError(f"{path.name} holds NaN")
        return math.inf if constant == "Infinity" else -math.inf
    return json.loads(path.read_text(), parse_constant=refuse)


def _number(value, name: str, faults: list[str], low: float = 0.0, high: float = math.inf, integer=False):
    if value is None:
        return None
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        faults.append(f"{name} = {value!r} is no number")
    elif not (low <= value <= high):
        faults.append(f"{name} = {value!r} outside [{low}, {high}]")
    elif integer and value != int(value):
        faults.append(f"{name} = {value!r} is not a count")
    return value


def platoon_metric_faults(metrics: dict, manifest: dict) -> list[str]:
    """Bounds every platoon metric has whatever the scenario (analysis/metrics.py): errors
    and jerks >= 0, RMS <= max, settling within the run, a collision iff a gap <= 0."""
    faults: list[str] = []
    duration = manifest.get("scenario", {}).get("simulation", {}).get("duration", math.inf)
    rows = [("overall", metrics["overall"])] + [(f"vehicle {v['vehicle']}", v) for v in metrics["vehicles"]]
    for where, row in rows:
        for name in ("spacing_error_rms", "spacing_error_max", "max_abs_jerk", "speed_error_rms",
                     "string_amplification"):
            _number(row.get(name), f"{where} {name}", faults)
        _number(row.get("settling_time"), f"{where} settling_time", faults, 0.0, duration + 1e-9)
        collisions = _number(row.get("collisions"), f"{where} collisions", faults, integer=True)
        gap = _number(row.get("min_gap"), f"{where} min_gap", faults, -math.inf)
        rms, top = row.get("spacing_error_rms"), row.get("spacing_error_max")
        if isinstance(rms, float) and isinstance(top, (int, float)) and rms > top * (1 + 1e-9) + 1e-12:
            faults.append(f"{where}: spacing error RMS {rms} > its max {top}")
        if isinstance(gap, (int, float)) and isinstance(collisions, (int, float)) and (gap <= 0) != (collisions > 0):
            faults.append(f"{where}: min_gap {gap} with {collisions} collisions")
    if metrics.get("runs", 0) < 1:
        faults.append(f"runs = {metrics.get('runs')!r}")
    for name in ("spacing_error_max", "spacing_error_rms", "min_gap", "max_abs_jerk"):
        if metrics["overall"].get(name) is None:  # n/a only where a metric has no value (settling, amplification)
            faults.append(f"overall {name} is n/a: the states were not finite")
    return faults


def junction_metric_faults(metrics: dict, manifest: dict) -> list[str]:
    """Counts are counts, no more vehicles cleared than there are (over every run), a delay
    only for a vehicle that crossed, energies >= 0. (A crossing gap may be negative without a
    conflict: two routes that do not cross may share the CA, junction/metrics.py.)"""
    faults: list[str] = []
    vehicles = len(metrics.get("occupancy_run0", [])) * metrics.get("runs", 1) or math.inf
    for where, row in [("overall", metrics["overall"])] + [(f"run {i}", r) for i, r in
                                                            enumerate(metrics.get("per_run", []))]:
        for name in ("conflicts", "conflicts_baseline"):
            _number(row.get(name), f"{where} {name}", faults, integer=True)
        cleared = _number(row.get("cleared"), f"{where} cleared", faults, 0, vehicles, integer=True)
        for name in ("energy", "energy_baseline"):
            _number(row.get(name), f"{where} {name}", faults)
        for name in ("mean_delay", "min_crossing_gap"):
            _number(row.get(name), f"{where} {name}", faults, -math.inf)
        if cleared == 0 and row.get("mean_delay") is not None:
            faults.append(f"{where}: a mean delay {row['mean_delay']} with no vehicle across")
    return faults


def manoeuvre_metric_faults(metrics: dict, manifest: dict) -> list[str]:
    """Counts are counts of at most the runs, a contact only at a gap <= 0 (manoeuvres/loop.py
    counts a collision where overlapping vehicles' gap is <= 0, and min_gap is the least of
    those gaps), a duration only for a manoeuvre that completed, peaks >= 0, settling within
    the run (manoeuvres/metrics.py)."""
    faults: list[str] = []
    duration = manifest.get("scenario", {}).get("simulation", {}).get("duration", math.inf)
    runs = _number(metrics.get("runs"), "runs", faults, 1, math.inf, integer=True) or 0
    collided = _number(metrics.get("collision_runs"), "collision_runs", faults, 0, runs, integer=True)
    gap = _number(metrics.get("min_gap"), "min_gap", faults, -math.inf)
    if isinstance(collided, int) and collided > 0 and isinstance(gap, (int, float)) and gap > 0:
        faults.append(f"{collided} collision runs with min_gap {gap}")
    for q, row in enumerate(metrics.get("manoeuvres", [])):
        where = f"manoeuvre {q} ({row.get('type')})"
        done = _number(row.get("completed"), f"{where} completed", faults, 0, runs, integer=True)
        for name in ("collision_runs", "settled_runs"):
            _number(row.get(name), f"{where} {name}", faults, 0, runs, integer=True)
        for name in ("messages_mean", "peak_decel", "peak_jerk", "others_spacing_error"):
            _number(row.get(name), f"{where} {name}", faults)
        mean = _number(row.get("duration_mean"), f"{where} duration_mean", faults, 0.0, duration + 1e-9)
        top = _number(row.get("duration_max"), f"{where} duration_max", faults, 0.0, duration + 1e-9)
        _number(row.get("settle_time_max"), f"{where} settle_time_max", faults, 0.0, duration + 1e-9)
        if (mean is None) != (done == 0):
            faults.append(f"{where}: duration_mean {mean} with {done} completed")
        if isinstance(mean, (int, float)) and isinstance(top, (int, float)) and mean > top * (1 + 1e-9) + 1e-12:
            faults.append(f"{where}: duration_mean {mean} > duration_max {top}")
    if not metrics.get("manoeuvres"):
        faults.append("no manoeuvre metrics")
    return faults


def summary_faults(path: Path, argv: list[str]) -> list[str]:
    """summary.csv: every statistic finite, but NaN where it has no value, as its ``_n``
    column says (campaign/summary.py): none of the n runs has the metric (n = 0, e.g. no
    run settled), or a spread of one run (n = 1); the runs per point as asked."""
    faults: list[str] = []
    runs = argv[argv.index("--runs") + 1] if "--runs" in argv else None
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            for name, cell in row.items():
                word = cell.strip().lower()
                if word in ("inf", "-inf", "infinity", "-infinity") or (word == "nan" and not _no_value(row, name)):
                    faults.append(f"summary.csv point {row.get('point')}: {name} = {cell}")
            if runs is not None and row.get("runs") != runs:
                faults.append(f"summary.csv point {row.get('point')}: {row.get('runs')} runs, --runs {runs}")
    return faults[:10]


def _no_value(row: dict, name: str) -> bool:
    """Whether statistic ``name`` (e.g. settling_time_ci_low) has no value by its ``_n`` column."""
    parts = name.split("_")
    for cut in range(len(parts) - 1, 0, -1):
        column = "_".join(parts[:cut]) + "_n"
        if column in row:
            n, stat = int(float(row[column])), "_".join(parts[cut:])
            return n == 0 or (n == 1 and stat in ("std", "ci_low", "ci_high", "low", "high"))
    return False
