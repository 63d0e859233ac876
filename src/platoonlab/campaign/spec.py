"""What a campaign is: a base scenario, the points of its grid, runs per point, and the work
units (a point and a chunk of its runs) they split into.

Seeds: point p runs with the seed ``SeedSequence(seed, spawn_key=(crc32(point),))`` draws,
where ``point`` is the canonical text of its values, and its run b with that seed and b
(:mod:`platoonlab.core.rng`). A run's numbers depend on its point and index alone: not on
the chunk it falls in, on the order units run in, or on the machine that runs them.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..core.errors import InputError
from ..core.scale import check_scenario, check_work
from ..scenario.load import LoadedScenario, dump, read_data, set_key, validate
from .grid import Axis, canonical, check_axes, label, make_axis, parse_vary, points

#: Runs per work unit when not chosen: large enough that a unit's fixed costs (model build,
#: process hop) vanish, small enough that a killed unit loses little and the bar moves.
DEFAULT_CHUNK = 100
#: The most points and units a campaign holds (each is an object in memory, a unit a file).
MAX_POINTS = 100_000
MAX_UNITS = 1_000_000
UNIT_FILE_BYTES = 16 * 2**10  # [B] a unit's metrics file (~5-10 KB measured for 100 runs of a platoon)


@dataclass(frozen=True)
class Unit:
    point: int
    first: int  # runs [first, stop) of the point
    stop: int

    @property
    def name(self) -> str:
        return f"p{self.point:05d}-r{self.first:07d}-{self.stop:07d}"


@dataclass
class Campaign:
    """A validated campaign: every point's scenario has been checked by its kind."""

    kind: str
    source: str
    base_dir: Path
    base: dict  # the base scenario's data (TOML parsed, no [sweep])
    axes: list[Axis]
    zipped: bool
    runs: int  # per point
    chunk: int
    timeseries_period: float | None
    points: list[dict[str, Any]]
    seeds: list[int]
    base_toml: str  # the resolved base scenario
    units: list[Unit] = field(default_factory=list)
    disk_bytes: int = 0  # [B] the folder's estimate: units' files and kept time series
    plot_metrics: list[str] | None = None  # the [sweep] table's plot (--plot replaces it)

    def point_data(self, p: int) -> dict:
        """The scenario data of point ``p``: the base with its values, its seed and runs."""
        data = copy.deepcopy(self.base)
        for key, value in self.points[p].items():
            set_key(data, key, copy.deepcopy(value), f"--vary {key}")
        data["seed"] = self.seeds[p]
        data["runs"] = self.runs
        return data

    def point_label(self, p: int) -> str:
        return ", ".join(f"{k}={label(v)}" for k, v in self.points[p].items()) or "(base)"

    def identity(self) -> dict:
        """What must match for a folder's units to belong to this campaign (resume)."""
        return {"kind": self.kind, "base_scenario_sha256": hashlib.sha256(self.base_toml.encode()).hexdigest(),
                "axes": [{"key": a.key, "values": list(a.values)} for a in self.axes],
                "mode": "zip" if self.zipped else "grid", "runs": self.runs, "chunk": self.chunk,
                "timeseries_period": self.timeseries_period}

    def identity_sha(self) -> str:
        return hashlib.sha256(canonical(self.identity()).encode()).hexdigest()

    def describe(self) -> dict:
        """campaign.json's fixed part."""
        return {"platoonlab_version": __version__, "source": self.source, **self.identity(),
                "identity_sha256": self.identity_sha(), "base_scenario": self.base_toml,
                "points": [{"point": p, "values": self.points[p], "label": self.point_label(p), "seed": self.seeds[p]}
                           for p in range(len(self.points))]}


def point_seed(seed: int, point: dict) -> int:
    """A point's seed from the scenario's and the point's values (see the module docstring)."""
    tag = zlib.crc32(canonical(point).encode())
    return int(np.random.SeedSequence(seed, spawn_key=(tag,)).generate_state(1, np.uint32)[0])


def build_campaign(target: str, vary: list[str] | None = None, zipped: bool | None = None, runs: int | None = None,
                   chunk: int | None = None, timeseries_period: float | None = None,
                   overrides: list[str] | tuple[str, ...] = ()) -> Campaign:
    """Read the scenario, its ``[sweep]`` table and the command line's axes, and check every
    point with its kind before any work (InputError naming the file and field)."""
    from ..kinds import get_kind

    data, source, base_dir = read_data(target, overrides)
    table = data.pop("sweep", None)
    sweep = None
    if table is not None:
        sweep = _sweep_table(data, table, source)
    if vary:
        axes = [parse_vary(item) for item in vary]
    elif sweep is not None:
        axes = [make_axis(key, list(values), f"sweep.vary.{key}") for key, values in sweep.vary.items()]
    else:
        raise InputError("nothing to vary: give --vary KEY=V1,V2,... or a [sweep] table", field="--vary",
                         source=source)
    if zipped is None:
        zipped = sweep is not None and sweep.mode == "zip"
    try:
        check_axes(axes, zipped)
    except InputError as exc:
        raise exc.located(source=source) from None
    n_points = min(len(a.values) for a in axes) if zipped else math.prod(len(a.values) for a in axes)
    if n_points > MAX_POINTS:  # before the grid is made: each point is checked, then held in memory
        raise InputError(f"{n_points:,} points: more than {MAX_POINTS:,}, the most a campaign holds", field="--vary",
                         source=source)
    grid = points(axes, zipped)
    base, base_toml = _base(data, grid[0], axes, source)
    runs = runs if runs is not None else (sweep.runs if sweep is not None and sweep.runs else base.runs)
    if runs < 1:
        raise InputError("must be at least 1", field="--runs")
    per_unit = min(chunk if chunk is not None and chunk >= 1 else DEFAULT_CHUNK, runs)
    n_units = n_points * -(-runs // per_unit)
    if n_units > MAX_UNITS:
        raise InputError(f"{n_points:,} points x {runs:,} runs in chunks of {per_unit} "
                         f"make {n_units:,} units, more than {MAX_UNITS:,}: fewer runs or a larger --chunk",
                         field="--runs", source=source)
    if timeseries_period is None and sweep is not None:
        timeseries_period = sweep.timeseries_period
    if timeseries_period is not None and not (math.isfinite(timeseries_period) and timeseries_period > 0):
        raise InputError("must be a positive period [s]", field="--timeseries")
    if chunk is not None and chunk < 1:
        raise InputError("must be at least 1", field="--chunk")
    kind = get_kind(base.kind, field="kind", source=source)
    campaign = Campaign(kind=base.kind, source=source, base_dir=base_dir, base=data, axes=axes, zipped=zipped,
                        runs=runs, chunk=min(chunk or DEFAULT_CHUNK, runs), timeseries_period=timeseries_period,
                        points=grid, seeds=[point_seed(base.seed, p) for p in grid], base_toml=base_toml)
    from ..kinds import check_requirements

    work = 0
    for p in range(len(grid)):
        loaded = campaign_point(campaign, p)
        try:
            check_requirements(kind.requirements(loaded.scenario), source)
            scale = check_scenario(kind, loaded, runs, runs_field="--runs")
            if scale is not None:
                work += runs * scale.steps * scale.vehicles
                check_work(work, f"{p + 1} of {len(grid)} points so far x {runs:,} runs", source, "--runs")
            kind.check(loaded)
        except InputError as exc:
            raise _at_point(exc, campaign, p) from None
        if timeseries_period is not None:
            _check_period(timeseries_period, loaded.scenario, source)
            campaign.disk_bytes += _series_bytes(kind, loaded, runs, timeseries_period)
    campaign.disk_bytes += n_units * UNIT_FILE_BYTES
    if sweep is not None and sweep.plot:
        campaign.plot_metrics = list(sweep.plot)
    campaign.units = [Unit(p, first, min(first + campaign.chunk, runs))
                      for p in range(len(grid)) for first in range(0, runs, campaign.chunk)]
    return campaign


def _sweep_table(data: dict, table, source: str):
    """The file's [sweep] table, validated by the header's schema (errors located in the file)."""
    from pydantic import ValidationError

    from ..scenario.header import SweepTable

    if not isinstance(table, dict):
        raise InputError("must be a table", source=source, field="sweep")
    try:
        return SweepTable.model_validate(table)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(x) for x in err["loc"])
        message = "unknown key" if err["type"] == "extra_forbidden" else err["msg"]
        raise InputError(message, source=source, field=f"sweep.{where}" if where else "sweep") from None


def _base(data: dict, first: dict, axes: list[Axis], source: str):
    """(header, text) of the base scenario: resolved when it validates on its own, else (it
    needs the grid's values, e.g. a loss model whose p is varied) as written, with the
    header read from the first point."""
    import tomli_w

    try:
        base = validate(copy.deepcopy(data), source)
        return base, dump(base)
    except InputError:
        pass
    probe = copy.deepcopy(data)
    for key, value in first.items():
        set_key(probe, key, copy.deepcopy(value), f"--vary {key}")
    try:
        header = validate(probe, source)
    except InputError as exc:
        raise located_at_point(exc, axes, first, source) from None
    return header, tomli_w.dumps(data)


def campaign_point(campaign: Campaign, p: int) -> LoadedScenario:
    """Point ``p`` as a loaded scenario (validated; errors name the varied key when it is the cause)."""
    try:
        scenario = validate(campaign.point_data(p), campaign.source)
    except InputError as exc:
        raise _at_point(exc, campaign, p) from None
    return LoadedScenario(scenario=scenario, source=campaign.source, base_dir=campaign.base_dir)


def _at_point(exc: InputError, campaign: Campaign, p: int) -> InputError:
    return located_at_point(exc, campaign.axes, campaign.points[p], campaign.source)


def located_at_point(exc: InputError, axes: list[Axis], point: dict, source: str) -> InputError:
    """An error of one point names the axis whose key it is in, and the point's values."""
    where = f" (at {', '.join(f'{k}={label(v)}' for k, v in point.items())})" if point else ""
    f = exc.field or ""
    for axis in axes:
        if f and (f == axis.key or f.startswith((axis.key + ".", axis.key + "[")) or axis.key.startswith(f + ".")):
            return InputError(f"{exc.message}{where}", source=source, field=f"--vary {axis.key}")
    return InputError(f"{exc.message}{where}", source=exc.source or source, field=exc.field)


def _series_bytes(kind, loaded, runs: int, period: float) -> int:
    """[B] on disk of one point's kept time series: its rows at ``period`` instead of the record period."""
    from ..core.resources import PARQUET_RATIO

    fp = kind.footprint(loaded)
    if fp is None:
        return 0
    sim = loaded.scenario.simulation
    kept = (sim.record_period or sim.dt) / period
    return int(fp.table_bytes_per_run * runs * kept * PARQUET_RATIO)


def _check_period(period: float, scenario, source: str) -> None:
    sim = scenario.simulation
    recorded = sim.record_period if sim.record_period is not None else sim.dt
    ratio = period / recorded
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise InputError(f"must be a multiple of the record period ({recorded:g} s)", field="--timeseries",
                         source=source)


def campaign_json_path(folder: Path) -> Path:
    return Path(folder) / "campaign.json"


def read_campaign_json(folder: Path) -> dict | None:
    try:
        return json.loads(campaign_json_path(folder).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
