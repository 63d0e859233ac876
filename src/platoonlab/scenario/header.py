"""What every scenario file starts with, whatever its kind (docs/architecture.md).

    schema_version, kind, name, description, notes, seed, runs,
    [simulation] duration, dt, record_period (+ the kind's own numerical choices)

A kind's schema subclasses :class:`ScenarioHeader` (and, for its time block,
:class:`TimeBlock`), so ``--set simulation.duration=20`` or ``--set runs=100`` mean the
same for every kind, and the run folder's manifest identifies every run alike.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, StringConstraints

NonNeg = Annotated[float, Field(ge=0)]
Prob = Annotated[float, Field(ge=0, le=1)]

#: A scenario name names its run folder (runs/NAME-TIMESTAMP): letters, digits, ".", "_" and
#: "-", no path separator and no leading dot, so a shared scenario file cannot write elsewhere.
Identifier = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_-][A-Za-z0-9._-]*$", max_length=120)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class TimeBlock(Strict):
    """The time grid of a run; kinds add their own numerical choices (integrator ...)."""

    dt: PositiveFloat = Field(0.01, description="integration step [s]")
    duration: PositiveFloat = Field(description="simulated horizon [s]")
    record_period: PositiveFloat | None = Field(
        None, description="recording period [s], a multiple of dt (default: every step)")


class SweepTable(Strict):
    """A campaign over this scenario (`platoonlab sweep`, docs/campaigns.md); `run` ignores it."""

    vary: dict[str, list[Any]] = Field(
        description='scenario key -> its values, e.g. {"network.loss.p" = [0.0, 0.1, 0.2]}')
    mode: Literal["grid", "zip"] = Field("grid", description="every combination (grid) or the i-th values together (zip)")
    runs: Annotated[int, Field(ge=1, strict=True)] | None = Field(None, description="runs per point (default: runs)")
    timeseries_period: PositiveFloat | None = Field(
        None, description="also keep each run's time series, every this many seconds [s] (default: metrics only)")
    plot: list[str] | None = Field(None, description="per-run metrics to plot against each parameter, as --plot "
                                                     "(default: spacing error, min gap, collisions ...)")


class ScenarioHeader(Strict):
    """The fields every kind shares. ``kind`` is narrowed to a literal by each kind."""

    schema_version: int = Field(description="version of the scenario schema (1)")
    kind: str = Field(description="the scenario kind (`platoonlab schema --kind`): platoon, junction ...")
    name: Identifier = Field(description="short identifier (letters, digits, '.', '_', '-'); names the run folder")
    description: str = Field("", description="one line shown by `platoonlab list`")
    notes: str = Field("", description="where the parameter values come from")
    seed: Annotated[int, Field(ge=0, strict=True)] = Field(
        0, description="root seed; run b uses SeedSequence(seed, spawn_key=(b, ...))")
    runs: Annotated[int, Field(ge=1, strict=True)] = Field(1, description="Monte Carlo replicas")
    simulation: TimeBlock
    sweep: SweepTable | None = Field(None, description="a parameter sweep over this scenario (`platoonlab sweep`)")
