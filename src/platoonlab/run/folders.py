"""Output folders that appear only when complete, are never silently replaced, and leave
nothing behind when a run is interrupted.

    with atomic_folder(out, force) as tmp:   # claims ``out`` now, before any work
        ... write into tmp ...               # ``.NAME.partial`` beside ``out``
    # on success tmp is renamed to ``out``; on any exception (SIGINT, SIGTERM) it is removed

Claiming: the run holds the OS lock (flock) of ``.NAME.platoonlab-lock`` beside ``out``
from start to end: of any number of runs on one ``out``, with or without ``--force``,
exactly one gets it and the others are refused at once. The kernel releases the lock when
its holder dies, however it dies: whoever takes it next (a run on ``out``, or any run into
the same parent folder, which sweeps them) finds what a killed holder left (its partial
folder, the old folder of a replacement cut between two renames) and restores ``out``.

Replacing (``--force``): every folder this module writes ends with an index
(``.platoonlab``) of the files and folders it wrote (size, time, sha256); a folder is
replaced only if it holds nothing else, unchanged, so a file a user put there or edited is
never deleted. The new folder and the old swap names in one step (``renameat2``), or, where
the file system cannot, by two renames that the next holder of the lock completes.
Signals are held during each step (core.signals.signals_deferred), so Ctrl-C never cuts one.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import tempfile
import weakref
from contextlib import contextmanager
from pathlib import Path

from .. import __version__
from ..core.errors import InputError
from ..core.signals import signals_deferred
from .legacy import sweep_legacy
from .locks import Held, Lock
from .renames import exchange

INDEX = ".platoonlab"  # the files and folders this folder holds, as written by platoonlab
LOCK = ".platoonlab-lock"  # .NAME.platoonlab-lock: held by the run writing NAME
PARTIAL = ".partial"  # .NAME.partial: the folder being written
OLD = ".partial-old"  # .NAME.partial-old: the replaced folder, between two renames
_HASHED_UP_TO = 64 << 20  # [bytes] larger files (Parquet tables) are recognised by size and time


def me() -> dict:
    """Who holds a lock: for the message of the run that is refused."""
    return {"pid": os.getpid(), "host": socket.gethostname(), "writer": f"platoonlab {__version__}"}


def lock_path(out: Path) -> Path:
    return out.parent / f".{out.name}{LOCK}"


def partial_path(out: Path) -> Path:
    return out.parent / f".{out.name}{PARTIAL}"


def old_path(out: Path) -> Path:
    return out.parent / f".{out.name}{OLD}"


def claim(out: Path, what: str = "run") -> Lock:
    """The lock of ``out``, or InputError (exit 2) at once if another process holds it."""
    try:
        return Lock.acquire(lock_path(out), me())
    except Held as held:
        who = held.note or {}
        by = f" (pid {who['pid']} on {who.get('host')})" if "pid" in who else ""
        raise InputError(f"is being written by another {what}{by}; choose another --out", field="--out",
                         source=str(out)) from None
    except OSError as exc:
        raise InputError(f"cannot lock the folder: {exc.strerror or exc}", field="--out", source=str(out)) from None


def _rmtree(path: Path) -> None:
    if os.path.islink(path):
        os.unlink(path)
    else:
        shutil.rmtree(path, ignore_errors=True)


def recover(out: Path) -> None:
    """Holding the lock of ``out``: finish what a killed holder left. A replacement cut
    between its two renames is completed (the new folder was complete) or undone."""
    new, old = partial_path(out), old_path(out)
    with signals_deferred():
        if os.path.lexists(old) and not os.path.lexists(out):
            os.rename(new if _indexed(new) else old, out)  # the new one is indexed before the renames
        for leftover in (new, old):
            if os.path.lexists(leftover):
                _rmtree(leftover)


def _indexed(folder: Path) -> bool:
    return folder.is_dir() and not folder.is_symlink() and (folder / INDEX).is_file()


def _target_of(entry: str) -> str | None:
    """``NAME`` of ``.NAME.partial``, ``.NAME.partial-old`` or ``.NAME.platoonlab-lock``."""
    if not entry.startswith("."):
        return None
    for suffix in (LOCK, OLD, PARTIAL):
        if entry.endswith(suffix) and len(entry) > len(suffix) + 1:
            return entry[1:-len(suffix)]
    return None


def sweep_partials(parent: Path) -> list[Path]:
    """Put right what killed runs left in ``parent`` (their locks are free), and the
    pid-named leftovers of the protocol before the locks (run/legacy.py); return the folders
    whose leftovers were removed."""
    try:
        entries = os.listdir(parent)
    except OSError:
        return []
    names = sorted({t for e in entries if (t := _target_of(e)) is not None})
    swept = sweep_legacy(Path(parent), entries)
    for name in names:
        out = Path(parent) / name
        try:
            lock = Lock.acquire(lock_path(out), None, patient=False)
        except (Held, OSError):
            continue  # a live run's, or not ours to touch
        try:
            if os.path.lexists(partial_path(out)) or os.path.lexists(old_path(out)):
                recover(out)
                swept.append(out)
        finally:
            lock.release()
    return swept


# --------------------------------------------------------------------------- index
def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def _entries(folder: Path):
    """(relative path, path) of everything under ``folder`` but its own index, sorted."""
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder).as_posix()
        if rel != INDEX:
            yield rel, path


def _write_index(folder: Path) -> None:
    files, dirs = {}, []
    for rel, path in _entries(folder):
        if path.is_symlink():
            continue
        if path.is_dir():
            dirs.append(rel)
        elif path.is_file():
            st = path.stat()
            files[rel] = {"size": st.st_size, "mtime_ns": st.st_mtime_ns,
                          "sha256": _sha256(path) if st.st_size <= _HASHED_UP_TO else None}
    index = {"writer": f"platoonlab {__version__}", "files": files, "dirs": dirs}
    (folder / INDEX).write_text(json.dumps(index, indent=1) + "\n", encoding="utf-8")


def _read_index(folder: Path) -> tuple[dict, set] | None:
    """(files, dirs) of the index, None when there is none or it is unreadable."""
    try:
        index = json.loads((folder / INDEX).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = index.get("files") if isinstance(index, dict) else None
    if not isinstance(files, dict):
        return None
    # Indexes of earlier versions list files by size only, and no folders: a folder is known
    # if a known file is in it.
    files = {k: v if isinstance(v, dict) else {"size": v} for k, v in files.items()}
    dirs = index.get("dirs")
    if not isinstance(dirs, list):
        dirs = {"/".join(Path(f).parts[:i]) for f in files for i in range(1, len(Path(f).parts))}
    return files, set(dirs)


def _unchanged(path: Path, record: dict) -> bool:
    st = path.stat()
    if st.st_size != record.get("size"):
        return False
    if record.get("mtime_ns") == st.st_mtime_ns:
        return True
    return record.get("sha256") is not None and _sha256(path) == record["sha256"]


def foreign_entry(folder: Path) -> str | None:
    """Why ``folder`` is not only what platoonlab wrote there (None: it is, or it is empty).
    Files are named before folders: a user's file in a folder of its own names the file."""
    entries = list(_entries(folder))
    if not entries:
        return None
    index = _read_index(folder)
    if index is None:
        return f"holds {entries[0][0]}, which platoonlab did not write (no index {INDEX} here)"
    files, dirs = index
    for rel, path in entries:
        if path.is_symlink():
            return f"holds {rel}, a link platoonlab did not make"
        if path.is_dir():
            continue
        if rel not in files:
            return f"holds {rel}, which platoonlab did not write"
        if not _unchanged(path, files[rel]):
            return f"holds {rel}, changed since platoonlab wrote it"
    for rel, path in entries:
        if path.is_dir() and rel not in dirs:
            return f"holds the folder {rel}/, which platoonlab did not make"
    return None


# --------------------------------------------------------------------------- writing
def _refuse_existing(out: Path, force: bool) -> bool:
    """True if an existing ``out`` is to be replaced; InputError when it may not be."""
    where = dict(field="--out", source=str(out))
    if not os.path.lexists(out):
        return False
    if out.is_symlink() or not out.is_dir():
        raise InputError("exists and is not a folder; refusing to replace it", **where)
    if not force:
        raise InputError("already exists (use --force to replace it)", **where)
    foreign = foreign_entry(out)
    if foreign is not None:
        raise InputError(f"{foreign}; refusing to replace it (move it away or choose another --out)", **where)
    return True


def make_parents(folder: Path, field: str = "--out") -> list[Path]:
    """Create the missing parents of ``folder``; return them (deepest last) to remove on failure."""
    missing = []
    parent = folder.parent
    while not os.path.lexists(parent):
        missing.insert(0, parent)
        parent = parent.parent
    for path in missing:
        try:
            path.mkdir()
        except FileExistsError:
            pass
        except OSError as exc:
            remove_empty(missing)
            raise InputError(f"cannot create {path}: {exc.strerror or exc}", field=field,
                             source=str(folder)) from None
    return missing


def remove_empty(folders: list[Path]) -> None:
    for path in reversed(folders):
        try:
            path.rmdir()
        except OSError:
            break


def _put_in_place(tmp: Path, out: Path, replace: bool) -> None:
    """``tmp`` (complete) becomes ``out``; an old ``out`` is removed only once it is not needed."""
    if not replace:
        try:
            os.rename(tmp, out)  # over nothing, or over an empty folder made meanwhile
        except OSError as exc:
            raise InputError(f"appeared while the run was writing it and is not empty ({exc.strerror}); "
                             "the run's results were not kept", field="--out", source=str(out)) from None
        return
    foreign = foreign_entry(out)  # again: a file may have been put there during the run
    if foreign is not None:
        raise InputError(f"{foreign} (since the run started); refusing to replace it, the run's results "
                         "were not kept", field="--out", source=str(out))
    if exchange(tmp, out):
        _rmtree(tmp)  # the old folder, now under the partial name
        return
    old = old_path(out)
    os.rename(out, old)  # a kill between these two: the next holder of the lock completes them
    os.rename(tmp, out)
    _rmtree(old)


@contextmanager
def atomic_folder(out_dir: Path, force: bool = False):
    """Claim ``out_dir``, yield a partial folder beside it, and put it in place on success."""
    out = Path(out_dir)
    if out.name in ("", ".", ".."):
        raise InputError("must name a new folder, not . or ..", field="--out", source=str(out_dir))
    made = make_parents(out)
    lock = None
    try:
        sweep_partials(out.parent)
        lock = claim(out)
        recover(out)
        replace = _refuse_existing(out, force)
        tmp = partial_path(out)
        tmp.mkdir()
    except BaseException:
        if lock is not None:
            lock.release()
        remove_empty(made)
        raise
    try:
        yield tmp
        with signals_deferred():  # from the index to the lock's release, one step for Ctrl-C
            _write_index(tmp)
            _put_in_place(tmp, out, replace)
            lock.release()
    except BaseException:
        with signals_deferred():
            _rmtree(tmp)
            lock.release()
            remove_empty(made)
        raise


# --------------------------------------------------------------------------- scratch
SCRATCH = "platoonlab-scratch-"


def _scratch_lock(folder: Path) -> Path:
    """Beside the folder, not in it: what the folder holds is copied into run folders."""
    return folder.with_name(folder.name + LOCK)


def _remove_scratch(path: Path, lock: Lock) -> None:
    with signals_deferred():
        shutil.rmtree(path, ignore_errors=True)
        lock.release()


def sweep_scratch() -> list[Path]:
    """Remove the scratch folders of runs that are gone from the system's temporary folder:
    those whose lock is free (and those a kill left before their lock existed, after a minute)."""
    import time

    removed = []
    for entry in Path(tempfile.gettempdir()).glob(f"{SCRATCH}*"):
        if entry.name.endswith(LOCK):
            if not os.path.lexists(str(entry)[:-len(LOCK)]):  # its folder removed, the lock left by a kill
                try:
                    Lock.acquire(entry, None, patient=False, create=False).release()
                except (Held, OSError):
                    pass
            continue
        if not entry.is_dir() or entry.is_symlink():
            continue
        try:
            lock = Lock.acquire(_scratch_lock(entry), None, patient=False, create=False)
        except Held:
            continue
        except OSError:  # no lock file: killed between making the folder and locking it, or now making it
            try:
                if time.time() - entry.stat().st_mtime > 60 and not any(entry.iterdir()):
                    entry.rmdir()
                    removed.append(entry)
            except OSError:
                pass
            continue
        _remove_scratch(entry, lock)
        removed.append(entry)
    return removed


class ScratchDir:
    """A temporary folder locked by its owner: removed by :meth:`cleanup` (or when it is
    collected, or at exit, SIGTERM included), and by the next run's :func:`sweep_scratch`
    if this one is killed."""

    def __init__(self, label: str):
        sweep_scratch()
        while True:
            self.path = Path(tempfile.mkdtemp(prefix=f"{SCRATCH}{label}-"))
            lock = Lock.acquire(_scratch_lock(self.path), me())
            if self.path.is_dir():  # not swept in the microseconds before it was locked
                break
            lock.release()
        self._finalizer = weakref.finalize(self, _remove_scratch, self.path, lock)

    def cleanup(self) -> None:
        self._finalizer()

    def __enter__(self) -> Path:
        return self.path

    def __exit__(self, *exc) -> None:
        self.cleanup()
