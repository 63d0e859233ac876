"""Campaigns: a scenario swept over a grid of parameter values, many runs per point, on
every core or a Dask cluster, resumable, aggregated with confidence intervals
(docs/campaigns.md).

    grid.py      axes and points (--vary, [sweep])
    spec.py      the campaign: points, seeds, work units; checked before any work
    unit.py      one unit on a worker: scenario data in, per-run metrics out
    backends.py  this process, a local process pool, Dask distributed
    store.py     the campaign folder: atomic unit files, resume, claim
    summary.py   per-point statistics (mean, CI, percentiles, Wilson rates)
    plots.py, report.py   figures against each parameter, report.html
    driver.py    all of the above in order
"""

from .backends import make_backend
from .driver import CampaignResult, run_campaign
from .spec import Campaign, build_campaign

__all__ = ["Campaign", "CampaignResult", "build_campaign", "make_backend", "run_campaign"]
