"""Sanity bounds of a job from the scenario's numbers alone, checked before anything is
built or allocated: steps x vehicles x runs. A job whose time grid and one run's recording
cannot fit in memory, or whose work is beyond any plausible intent, is refused (exit 2)
with its figures, instead of failing later with a MemoryError or running for weeks.

The exact estimate of a kind (core/resources.py: Footprint) follows once the model is built;
these bounds are lower bounds of it, so they never refuse a job the exact one would accept.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .errors import InputError
from .resources import available_memory, gib

#: Vehicle-steps beyond which a job is taken for a mistake: ~28 h at the ~1e8 vehicle-steps/s
#: measured on this project's 2-core machine (benchmarks/README.md). PLATOONLAB_MAX_WORK raises it.
MAX_WORK = 1e13
RATE = 1e8  # [vehicle-steps/s] for the message's hours


@dataclass(frozen=True)
class Scale:
    steps: int  # simulation steps of one run
    recorded: int  # recorded instants of one run
    vehicles: int

    @classmethod
    def of(cls, simulation, vehicles: int) -> "Scale":
        """From a TimeBlock (dt, duration, record_period): Python integers, never overflowing."""
        ratios = (simulation.duration / simulation.dt, (simulation.record_period or simulation.dt) / simulation.dt)
        if not all(math.isfinite(r) for r in ratios):
            raise InputError(f"duration / dt = {ratios[0]:g} steps and record_period / dt = {ratios[1]:g}: "
                             "not a finite number of steps", field="simulation")
        steps = max(1, math.ceil(ratios[0] - 1e-9))
        every = max(1, round(ratios[1]))
        return cls(steps, steps // every + 1, int(vehicles))

    @property
    def memory_lower_bound(self) -> int:
        """[B] time grid and leader profile (3 arrays of steps + 1) and one run's states
        (position, speed, acceleration, control per vehicle at every recorded instant)."""
        return 8 * (3 * (self.steps + 1) + 4 * self.recorded * self.vehicles)


def max_work() -> float:
    try:
        return float(os.environ.get("PLATOONLAB_MAX_WORK", MAX_WORK))
    except ValueError:
        return MAX_WORK


def check_scale(scale: Scale, runs: int, source: str | None = None, runs_field: str = "runs") -> None:
    """InputError when one run cannot fit in memory or the whole job is beyond :data:`MAX_WORK`."""
    need = scale.memory_lower_bound
    memory = available_memory()
    if memory is not None and need > memory:
        raise InputError(f"one run of {scale.vehicles} vehicles over {scale.steps:,} steps needs at least "
                         f"~{gib(need)} of memory (time grid and recording), {gib(memory)} is available; "
                         "shorten simulation.duration or raise simulation.dt / simulation.record_period",
                         source=source, field="simulation")
    check_work(runs * scale.steps * scale.vehicles, f"{runs:,} runs x {scale.steps:,} steps x {scale.vehicles} "
               "vehicles", source, runs_field)


def check_work(work: int, what: str, source: str | None, field: str) -> None:
    bound = max_work()
    if work > bound:
        hours = work / RATE / 3600
        raise InputError(f"~{work:.2e} vehicle-steps ({what}), ~{hours:,.0f} h at {RATE:.0e} vehicle-steps/s: "
                         f"beyond the sanity bound of {bound:.0e} (set PLATOONLAB_MAX_WORK to allow more)",
                         source=source, field=field)


def scale_of(kind, scenario) -> Scale | None:
    count = kind.vehicle_count(scenario)
    return None if count is None else Scale.of(scenario.simulation, count)


def check_scenario(kind, loaded, runs: int | None = None, runs_field: str = "runs") -> Scale | None:
    """:func:`check_scale` of a loaded scenario of ``kind`` (``runs``: the scenario's by default)."""
    try:
        scale = scale_of(kind, loaded.scenario)
        if scale is not None:
            check_scale(scale, loaded.scenario.runs if runs is None else runs, runs_field=runs_field)
    except InputError as exc:
        raise exc.located(source=loaded.source) from None
    return scale
