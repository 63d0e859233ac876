"""Metric components over a run's chunks: their per-run values gathered and summarized."""

from __future__ import annotations

import math

import numpy as np


class ExtraMetrics:
    """The scenario's ``[[metrics.extra]]``, fed chunk by chunk (a platoon is simulated in
    chunks of runs); ``finish`` gives metrics.json's ``extra`` and the per-run values."""

    def __init__(self, specs: list):
        from . import resolve

        self.metrics = []
        for spec in specs:
            cls = resolve("metric", spec.type, spec.entry)
            self.metrics.append((spec.type if spec.type != "python" else cls.name, cls(cls.Params(**spec.params))))
        self.values: dict[tuple[str, str], list[np.ndarray]] = {}

    def add(self, result) -> None:
        n_runs = result.states.shape[1]
        for name, metric in self.metrics:
            for value, per_run in metric.per_run(result).items():
                per_run = np.asarray(per_run, dtype=float).reshape(-1)
                if per_run.size != n_runs:
                    raise ValueError(f"metric {name!r}: {value} has {per_run.size} values for {n_runs} runs")
                self.values.setdefault((name, value), []).append(per_run)

    def finish(self) -> tuple[dict, dict]:
        """(metrics.json's extra: {metric: {value: mean, min, max, runs}}, {value: (B,)})."""
        extra: dict = {}
        per_run: dict = {}
        for (name, value), chunks in self.values.items():
            runs = np.concatenate(chunks)
            finite = runs[np.isfinite(runs)]
            stat = (lambda f: float(f(finite)) if finite.size else math.nan)
            extra.setdefault(name, {})[value] = {"mean": stat(np.mean), "min": stat(np.min), "max": stat(np.max),
                                                 "runs": [float(x) for x in runs]}
            per_run[value] = runs
        return extra, per_run
