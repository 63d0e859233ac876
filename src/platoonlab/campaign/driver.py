"""Drive a campaign: claim its folder, run the units it lacks on a backend, save each as it
finishes, then aggregate (summary, plots, report). Interrupted at any point, the same call
again runs only the missing units (docs/campaigns.md)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..core.errors import InputError
from ..core.resources import check_disk
from .backends import ClusterLost
from .spec import Campaign, Unit
from .store import CampaignStore
from .unit import UnitTask


@dataclass
class CampaignResult:
    folder: Path
    ran: int  # units run by this call
    runs_ran: int  # their runs
    skipped: int  # units found done (resumed)
    elapsed: float  # [s] of this call's unit phase
    rows: list[dict]  # the summary rows
    backend: str
    plots: list[tuple[Path, str]]


def unit_task(campaign: Campaign, unit: Unit, point_data: dict | None = None) -> UnitTask:
    return UnitTask(name=unit.name, point=unit.point, first=unit.first, stop=unit.stop,
                    data=point_data if point_data is not None else campaign.point_data(unit.point),
                    source=campaign.source, base_dir=str(campaign.base_dir),
                    timeseries_period=campaign.timeseries_period)


def _tasks(campaign: Campaign, units: list[Unit]):
    cache: dict[int, dict] = {}
    for unit in units:
        if unit.point not in cache:
            cache = {unit.point: campaign.point_data(unit.point)}  # units come point by point
        yield unit_task(campaign, unit, cache[unit.point])


def run_campaign(campaign: Campaign, folder: Path, backend, force: bool = False, resume: bool = False,
                 progress: Callable[[int, int, str], None] | None = None, report: bool = True,
                 plot_metrics: list[str] | None = None) -> CampaignResult:
    """Run what ``folder`` lacks of ``campaign`` on ``backend``; ``progress(done, total, note)``."""
    from .summary import summarize, write_summary

    check_disk(campaign.disk_bytes, Path(folder), "--out")
    store = CampaignStore.open(folder, campaign, force=force, resume=resume)
    try:
        pending = store.pending()
        skipped = store.done_count()
        total = len(campaign.units)
        start = time.perf_counter()
        if progress is not None:
            progress(skipped, total, backend.description)
        try:
            for output in backend.run(_tasks(campaign, pending)):
                store.save_unit(output)
                if progress is not None:
                    progress(store.done_count(), total, backend.description)
        except ClusterLost as exc:
            raise InputError(f"{exc}: the {store.done_count()} finished units of {total} are kept in {store.folder}; "
                             "run the same command again to resume (with --scheduler, or --jobs N locally)",
                             field="--scheduler") from None
        finally:
            store.write_status(force=True)
        elapsed = time.perf_counter() - start
        rows = summarize(campaign, store)
        write_summary(rows, store.folder)
        plots = []
        if report:
            from .plots import write_campaign_plots
            from .report import write_campaign_report

            plots = write_campaign_plots(campaign, rows, store.folder, plot_metrics)
            store.record_plots([path for path, _ in plots])
            write_campaign_report(campaign, rows, store.folder, plots, plot_metrics)
        return CampaignResult(store.folder, len(pending), sum(u.stop - u.first for u in pending), skipped, elapsed,
                              rows, backend.description, plots)
    finally:
        store.release()
