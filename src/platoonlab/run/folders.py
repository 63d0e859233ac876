"""Output folders that appear only when complete, are never silently replaced, and leave
nothing behind when a run is interrupted.

    with atomic_folder(out, force) as tmp:   # claims ``out`` now, before any work
        ... write into tmp ...               # ``.NAME.partial-PID`` beside ``out``
    # on success tmp is renamed to ``out``; on any exception (SIGTERM included, see cli) it is removed

Claiming: ``out`` is created at entry with ``os.mkdir`` (atomic: of two runs on one ``out``
the second is refused at once) and holds only an owner file until the complete folder is
renamed over it. Every folder this module writes ends with an index (``.platoonlab``) of
the files it wrote; ``--force`` replaces a folder only if it holds nothing else, so a file a
user put there is never deleted. Partial folders and claims name their owner (pid, process
start time, host); the next run removes those whose owner is gone (SIGKILL, OOM killer).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .. import __version__
from ..core.errors import InputError

INDEX = ".platoonlab"  # the files this folder holds, as written by platoonlab
OWNER = ".platoonlab-owner"  # who is writing this claim / partial folder
PARTIAL = ".partial-"
#: What run folders of versions without an index hold: replaced by --force only if nothing else is there.
_LEGACY = ("scenario.toml", "manifest.json", "metrics.json", "report.html", "compare.json", "compare.md",
           "certificate.json")
_LEGACY_DIRS = ("plots", "certificate", "sumo", "runs")


# --------------------------------------------------------------------------- owners
def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (/proc), None where unknown."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _me() -> dict:
    return {"pid": os.getpid(), "start": _start_time(os.getpid()), "host": socket.gethostname(),
            "writer": f"platoonlab {__version__}"}


def _owner_alive(owner: dict) -> bool:
    """Is the process that wrote ``owner`` still running? (Another host's: assume so.)"""
    if owner.get("host") != socket.gethostname():
        return True
    pid = owner.get("pid")
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # someone else's live process
    start = _start_time(pid)
    return start is None or owner.get("start") in (None, start)  # a reused pid has another start time


def _read_owner(folder: Path) -> dict | None:
    try:
        owner = json.loads((folder / OWNER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return owner if isinstance(owner, dict) else None


def _write_owner(folder: Path) -> None:
    (folder / OWNER).write_text(json.dumps(_me()) + "\n", encoding="utf-8")


def _abandoned(folder: Path) -> bool:
    owner = _read_owner(folder)
    if owner is None and _at_most_an_owner(folder):
        # Killed between making the folder and writing its owner, or while writing it:
        # the pid in the folder's name is its owner's (on this host; a live process of
        # another host sharing the folder would only lose an empty folder and fail).
        owner = _owner_named_by(folder.name)
    return owner is not None and not _owner_alive(owner)


def _at_most_an_owner(folder: Path) -> bool:
    try:
        return all(entry.name == OWNER for entry in folder.iterdir())
    except OSError:
        return False


def _owner_named_by(name: str) -> dict | None:
    """The owner a partial or scratch folder's name gives: ``...{PARTIAL}{pid}[-...]``."""
    pid = name.rsplit(PARTIAL, 1)[-1].split("-", 1)[0]
    return {"pid": int(pid), "start": None, "host": socket.gethostname()} if pid.isdigit() else None


def sweep_partials(parent: Path) -> list[Path]:
    """Remove the partial folders in ``parent`` whose owner is gone; return them."""
    removed = []
    try:
        entries = list(Path(parent).iterdir())
    except OSError:
        return removed
    for entry in entries:
        if entry.name.startswith(".") and PARTIAL in entry.name and entry.is_dir() and not entry.is_symlink():
            if _abandoned(entry):
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
    return removed


# --------------------------------------------------------------------------- index
def _files(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_size for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.is_symlink() and p.name not in (INDEX, OWNER)}


def _write_index(folder: Path) -> None:
    files = _files(folder)
    (folder / INDEX).write_text(json.dumps({"writer": f"platoonlab {__version__}", "files": files}, indent=1) + "\n",
                                encoding="utf-8")


def _foreign_file(folder: Path) -> str | None:
    """The first file in ``folder`` that platoonlab did not write (None: all are its own)."""
    try:
        index = json.loads((folder / INDEX).read_text(encoding="utf-8"))
        known = set(index["files"]) if isinstance(index, dict) and isinstance(index.get("files"), dict) else None
    except (OSError, ValueError, KeyError):
        known = None
    for path in sorted(folder.rglob("*")):
        if path.is_dir() and not path.is_symlink():
            continue
        rel = str(path.relative_to(folder))
        if path.name in (INDEX, OWNER) and path.parent == folder:
            continue
        if path.is_symlink():
            return rel
        if known is not None:
            if rel not in known:
                return rel
        elif not (rel in _LEGACY or rel.split(os.sep)[0] in _LEGACY_DIRS or rel.endswith(".parquet")):
            return rel
    return None


# --------------------------------------------------------------------------- claiming
def _claim(out_dir: Path, force: bool) -> bool:
    """Claim ``out_dir``: True if we created it (empty but for our owner file), False if an
    existing folder is to be replaced (``force``). InputError when it may not be touched."""
    where = dict(field="--out", source=str(out_dir))
    for _ in range(2):
        try:
            os.mkdir(out_dir)
        except FileExistsError:
            pass
        except OSError as exc:
            raise InputError(f"cannot create the folder: {exc.strerror or exc}", **where) from None
        else:
            _write_owner(out_dir)
            return True
        if out_dir.is_symlink() or not out_dir.is_dir():
            raise InputError("exists and is not a folder; refusing to replace it", **where)
        owner = _read_owner(out_dir)
        if owner is not None and _owner_alive(owner):
            raise InputError(f"is being written by another run (pid {owner.get('pid')}); choose another --out",
                             **where)
        if owner is not None:  # a claim left by a killed run
            (out_dir / OWNER).unlink(missing_ok=True)
            if not any(out_dir.iterdir()):
                out_dir.rmdir()
                continue
        break
    if not force:
        raise InputError("already exists (use --force to replace it)", **where)
    foreign = _foreign_file(out_dir)
    if foreign is not None:
        raise InputError(f"holds {foreign}, which platoonlab did not write; refusing to replace it "
                         "(move it away or choose another --out)", **where)
    return False


@contextmanager
def atomic_folder(out_dir: Path, force: bool = False):
    """Claim ``out_dir``, yield a partial folder beside it, and put it in place on success."""
    out_dir = Path(out_dir)
    if out_dir.name in ("", ".", ".."):
        raise InputError("must name a new folder, not . or ..", field="--out", source=str(out_dir))
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {out_dir.parent}: {exc.strerror or exc}", field="--out",
                         source=str(out_dir)) from None
    sweep_partials(out_dir.parent)
    claimed = _claim(out_dir, force)
    tmp = out_dir.parent / f".{out_dir.name}{PARTIAL}{os.getpid()}"
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        _write_owner(tmp)
        yield tmp
        (tmp / OWNER).unlink()
        _write_index(tmp)
        if claimed:
            (out_dir / OWNER).unlink()
            os.rename(tmp, out_dir)  # over our empty claim: atomic
        else:
            old = out_dir.parent / f".{out_dir.name}{PARTIAL}{os.getpid()}-old"
            os.rename(out_dir, old)
            os.rename(tmp, out_dir)
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if claimed and out_dir.is_dir() and _read_owner(out_dir) == _me():
            (out_dir / OWNER).unlink(missing_ok=True)
            try:
                out_dir.rmdir()
            except OSError:
                pass
        raise


def sweep_scratch() -> list[Path]:
    """Remove the scratch folders of runs that are gone from the system's temporary folder."""
    removed = []
    for entry in Path(tempfile.gettempdir()).glob(f"platoonlab-*{PARTIAL}*"):
        if entry.is_dir() and not entry.is_symlink() and _abandoned(entry):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


class ScratchDir:
    """A temporary folder that names its owner: removed by :meth:`cleanup` (or at exit,
    SIGTERM included), and by the next run's :func:`sweep_scratch` if this one is killed."""

    def __init__(self, label: str):
        sweep_scratch()
        self._tmp = tempfile.TemporaryDirectory(prefix=f"platoonlab-{label}{PARTIAL}{os.getpid()}-")
        self.path = Path(self._tmp.name)
        _write_owner(self.path)

    def cleanup(self) -> None:
        self._tmp.cleanup()

    def __enter__(self) -> Path:
        return self.path

    def __exit__(self, *exc) -> None:
        self.cleanup()
