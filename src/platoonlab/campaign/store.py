"""A campaign folder: what a sweep has done, kept so that no finished unit is lost or run twice.

    DIR/campaign.json            the campaign (base scenario resolved, grid, seeds, version)
                                 and each unit's status, rewritten atomically as units finish
    DIR/scenario.toml            the base scenario, resolved
    DIR/units/UNIT.parquet       one file per finished unit: point, run, one column per metric
    DIR/timeseries/UNIT.TABLE.parquet   its time series, when asked (written before the unit's file)
    DIR/summary.parquet, summary.csv, plots/, report.html   the aggregation (campaign/summary.py)

A unit's file is written under a temporary name, flushed to disk and renamed into place:
it exists complete or not at all, whenever the driver or a worker is killed. Which units
are done is read from the files alone, so a resumed sweep runs exactly the missing ones.
While a driver works on DIR it holds the OS lock of .DIR.platoonlab-lock beside it
(run/folders.py): a second driver is refused at once, a killed driver's lock is free.
``--force`` clears only what platoonlab wrote: the files above by name, units/ and
timeseries/ files by the unit names' pattern, plots/ by the list it keeps of them.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from pathlib import Path

from ..core.errors import InputError
from ..run.folders import claim, make_parents, remove_empty
from .spec import Campaign, Unit, read_campaign_json

#: What platoonlab writes into a campaign folder (``--force`` removes these and nothing else);
#: .platoonlab-owner: the claim of earlier versions.
OWN_FILES = ("campaign.json", "scenario.toml", "summary.parquet", "summary.csv", "report.html", ".platoonlab-owner")
OWN_DIRS = ("units", "timeseries", "plots")
TMP = ".tmp-"
PLOTS_INDEX = ".platoonlab"  # plots/.platoonlab: the figures platoonlab drew there
#: A unit's file (units/) and its time series (timeseries/): p00003-r0000100-0000200[.links].parquet
_UNIT_FILE = re.compile(r"(\.tmp-\d+-)?p\d{5}-r\d{7}-\d{7}(\.[a-z_]+)?\.parquet")


def _fsync_replace(tmp: Path, path: Path) -> None:
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def write_json_atomically(path: Path, data: dict) -> None:
    tmp = path.with_name(f"{TMP}{os.getpid()}-{path.name}")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    _fsync_replace(tmp, path)


def write_parquet_atomically(table, path: Path) -> None:
    import pyarrow.parquet as pq

    from ..run.sink import key_columns

    tmp = path.with_name(f"{TMP}{os.getpid()}-{path.name}")
    try:
        pq.write_table(table, tmp, use_dictionary=key_columns(table.schema))
        _fsync_replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class CampaignStore:
    """The folder of one campaign, claimed by this driver until :meth:`release`."""

    STATUS_EVERY = 2.0  # [s] between rewrites of campaign.json's unit status

    def __init__(self, folder: Path, campaign: Campaign):
        self.folder = Path(folder)
        self.campaign = campaign
        self.units_dir = self.folder / "units"
        self.series_dir = self.folder / "timeseries"
        self._last_status = 0.0
        self._done: set[str] = set()

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, folder: Path, campaign: Campaign, force: bool = False, resume: bool = False) -> "CampaignStore":
        """Claim ``folder`` for ``campaign``: a new folder, the same campaign (resumed), or,
        with ``force``, another campaign's folder emptied. InputError (exit 2) otherwise;
        a refused call leaves no folder it made."""
        folder = Path(folder)
        where = dict(field="--out", source=str(folder))
        if folder.name in ("", ".", ".."):
            raise InputError("must name a campaign folder, not . or ..", **where)
        if os.path.lexists(folder) and (folder.is_symlink() or not folder.is_dir()):
            raise InputError("exists and is not a folder", **where)
        if resume and not os.path.lexists(folder):
            raise InputError("nothing to resume: no such folder", field="--resume", source=str(folder))
        made = make_parents(folder)
        lock = None
        try:
            lock = claim(folder, "sweep")
            new = not os.path.lexists(folder)
            try:
                folder.mkdir(exist_ok=True)
            except OSError as exc:
                raise InputError(f"cannot create the folder: {exc.strerror or exc}", **where) from None
            if new:
                made.append(folder)
            store = cls(folder, campaign)
            store._lock = lock
            store._adopt(force, resume)
        except BaseException:
            if lock is not None:
                if made and made[-1] == folder:
                    shutil.rmtree(folder, ignore_errors=True)  # ours, made just now: nothing of a user's
                    made.pop()
                lock.release()
            remove_empty(made)
            raise
        return store

    def _adopt(self, force: bool, resume: bool) -> None:
        where = dict(field="--out", source=str(self.folder))
        existing = read_campaign_json(self.folder)
        others = [p.name for p in self.folder.iterdir() if p.name != ".platoonlab-owner"]
        if existing is None and resume:
            raise InputError("nothing to resume: no campaign in this folder", field="--resume", source=str(self.folder))
        if existing is None and others and not force:
            if (self.folder / "campaign.json").exists():
                raise InputError("campaign.json is unreadable; use --force to start this campaign anew", **where)
            raise InputError(f"is not a campaign folder (it holds {sorted(others)[0]}); choose another --out",
                             **where)
        replace = existing is None or existing.get("identity_sha256") != self.campaign.identity_sha()
        if existing is not None and replace and not force:
            raise InputError("holds another campaign (a different scenario, grid, runs or chunk); "
                             "use --force to replace it, or another --out", **where)
        if replace and others:
            foreign = self._foreign()
            if foreign is not None:
                raise InputError(f"holds {foreign}, which platoonlab did not write; refusing to replace it "
                                 "(move it away or choose another --out)", **where)
            self._clear()
        self.units_dir.mkdir(exist_ok=True)
        for leftover in list(self.units_dir.glob(f"{TMP}*")) + list(self.folder.glob(f"{TMP}*")):
            leftover.unlink(missing_ok=True)  # a killed driver's half-written file
        if self.series_dir.is_dir():
            for leftover in self.series_dir.glob(f"{TMP}*"):
                leftover.unlink(missing_ok=True)
        names = {u.name for u in self.campaign.units}
        self._done = {p.stem for p in self.units_dir.glob("*.parquet")} & names
        (self.folder / "scenario.toml").write_text(self.campaign.base_toml, encoding="utf-8")
        self.write_status(force=True)

    def _foreign(self) -> str | None:
        """The first entry of the folder that platoonlab did not write (None: all are its own)."""
        for path in sorted(self.folder.iterdir()):
            if path.name in OWN_FILES or path.name.startswith(TMP):
                if path.is_file() and not path.is_symlink():
                    continue
                return path.name
            if path.name in OWN_DIRS and path.is_dir() and not path.is_symlink():
                inner = self._foreign_in(path)
                if inner is not None:
                    return inner
                continue
            return path.name
        return None

    def _foreign_in(self, folder: Path) -> str | None:
        if folder.name == "plots":
            try:
                own = set(json.loads((folder / PLOTS_INDEX).read_text(encoding="utf-8")))
            except (OSError, ValueError, TypeError):
                own = set()
            own.add(PLOTS_INDEX)
            ok = lambda name: name in own or name.startswith(TMP)  # noqa: E731
        else:
            ok = _UNIT_FILE.fullmatch
        for path in sorted(folder.iterdir()):
            if path.is_symlink() or not path.is_file() or not ok(path.name):
                return f"{folder.name}/{path.name}"
        return None

    def _clear(self) -> None:
        for name in OWN_FILES:
            (self.folder / name).unlink(missing_ok=True)
        for name in OWN_DIRS:
            shutil.rmtree(self.folder / name, ignore_errors=True)

    # ------------------------------------------------------------------ units
    def pending(self) -> list[Unit]:
        return [u for u in self.campaign.units if u.name not in self._done]

    def done_count(self) -> int:
        return len(self._done)

    def save_unit(self, output) -> None:
        """The unit's time series first, its metrics file last: that file marks it done."""
        if output.timeseries:
            self.series_dir.mkdir(exist_ok=True)
            for table_name, table in output.timeseries.items():
                write_parquet_atomically(table, self.series_dir / f"{output.name}.{table_name}.parquet")
        write_parquet_atomically(output.metrics, self.units_dir / f"{output.name}.parquet")
        self._done.add(output.name)
        self.write_status()

    def unit_files(self, point: int) -> list[Path]:
        return sorted(self.units_dir.glob(f"p{point:05d}-*.parquet"))

    def write_status(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_status < self.STATUS_EVERY:
            return
        self._last_status = now
        units = [{"unit": u.name, "point": u.point, "runs": [u.first, u.stop],
                  "status": "done" if u.name in self._done else "pending"} for u in self.campaign.units]
        status = {"total": len(units), "done": len(self._done), "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        write_json_atomically(self.folder / "campaign.json",
                              {**self.campaign.describe(), "status": status, "units": units})

    def record_plots(self, paths: list[Path]) -> None:
        """Say which files of plots/ platoonlab drew (so that ``--force`` may remove them)."""
        plots = self.folder / "plots"
        if plots.is_dir():
            try:
                known = set(json.loads((plots / PLOTS_INDEX).read_text(encoding="utf-8")))
            except (OSError, ValueError, TypeError):
                known = set()
            write_json_atomically(plots / PLOTS_INDEX, sorted(known | {Path(p).name for p in paths}))

    def release(self) -> None:
        lock = getattr(self, "_lock", None)
        if lock is not None:
            lock.release()
