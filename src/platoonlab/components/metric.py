"""The metric contract: one number per run, from a simulated result.

A metric component is a subclass of :class:`Metric` with ``name`` (its ``type`` in the
scenario's ``[[metrics.extra]]``), ``summary``, optionally ``Params`` (a pydantic model of
its ``params``) and :meth:`Metric.per_run`. Its values go to ``metrics.json`` under
``extra.<name>`` (mean, min, max over the runs and each run's value) and, one scalar per run,
to a campaign's summary, as every built-in per-run metric does.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict


class NoParams(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Metric:
    name: ClassVar[str]
    summary: ClassVar[str] = ""
    Params: ClassVar[type[BaseModel]] = NoParams

    def __init__(self, params: BaseModel):
        self.params = params

    def per_run(self, result) -> dict[str, np.ndarray]:
        """{value name: (B,) one value per run} of a :class:`~platoonlab.core.model.SimResult`
        (its runs only: a platoon is simulated in chunks of runs)."""
        raise NotImplementedError
