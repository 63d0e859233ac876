"""Leftovers of the folder protocol before the OS locks (run/folders.py), whose names carry
their writer's pid: ``.NAME.partial-PID`` (the folder a run was writing), ``.NAME.partial-PID-old``
(the folder a ``--force`` run was replacing, between its two renames) and ``NAME`` holding only
``.platoonlab-owner`` (a run's claim). Nothing released them but a later run on the same
``--out``, or nothing at all (issue 27: 5.3 MB pairs stayed for good).

The first run into the same parent puts them right, for each writer that is dead on this
host and each folder that holds only what that protocol wrote (an owner file naming the
pid, or an index with nothing else): complete results (an indexed partial) take the place
of a missing ``NAME`` or of the run's empty claim; a replacement cut between its renames is
completed so, or undone (the replaced folder back); the rest is removed. A live writer's, a
reused pid's (another start time), another host's, or a folder holding anything else stays.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
from pathlib import Path

LEGACY = re.compile(r"^\.(?P<name>.+)\.partial-(?P<pid>[0-9]+)(?P<old>-old)?$")
OWNER = ".platoonlab-owner"  # {"pid", "start", "host"} of the writer, in claims and partial folders


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (/proc/PID/stat field 22)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _alive(pid: int, start: str | None = None) -> bool:
    if pid <= 0:
        return True  # not a process a folder can name: keep the folder
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process: alive
    now = _start_time(pid)
    return start is None or now is None or now == start  # another start time: the pid was reused


def _owner(folder: Path) -> dict | None:
    try:
        owner = json.loads((folder / OWNER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return owner if isinstance(owner, dict) else None


def _writer_gone(pid: int, folders: list[Path]) -> bool:
    """The writer of these folders (named by ``pid``) is dead on this host."""
    for folder in folders:
        owner = _owner(folder)
        if owner is not None:
            if owner.get("pid") != pid or owner.get("host") != socket.gethostname():
                return False  # another process's file, or another host's run: not ours to judge
            return not _alive(pid, owner.get("start") if isinstance(owner.get("start"), str) else None)
    return not _alive(pid)


def _platoonlabs(folder: Path) -> bool:
    """Holds only what the pid protocol wrote: nothing, its owner file, or an indexed folder
    with nothing the index lacks (its owner file aside)."""
    from .folders import INDEX, foreign_entry

    if folder.is_symlink() or not folder.is_dir():
        return False
    names = set(os.listdir(folder))
    if names <= {OWNER}:
        return True
    if INDEX not in names:
        return OWNER in names and _owner(folder) is not None  # a run cut while writing: its owner names it
    if OWNER in names:
        return False
    return foreign_entry(folder) is None


def _indexed(folder: Path) -> bool:
    from .folders import INDEX

    return folder.is_dir() and not folder.is_symlink() and (folder / INDEX).is_file() and not (folder / OWNER).exists()


def _empty_claim(out: Path, pid: int) -> bool:
    """``out`` is the claim of the run ``pid``: an empty folder, or one holding its owner file."""
    if out.is_symlink() or not out.is_dir():
        return False
    names = set(os.listdir(out))
    return not names or (names == {OWNER} and (_owner(out) or {}).get("pid") == pid)


def _remove(folder: Path) -> None:
    shutil.rmtree(folder, ignore_errors=True)


def sweep_legacy(parent: Path, entries: list[str]) -> list[Path]:
    """Put right the pid-named leftovers among ``entries`` (the names in ``parent``) whose
    writer is dead; return the ``--out`` folders put right."""
    from .folders import lock_path
    from .locks import Held, Lock

    groups: dict[tuple[str, int], dict[str, Path]] = {}
    for entry in entries:
        match = LEGACY.match(entry)
        if match:
            key = (match["name"], int(match["pid"]))
            groups.setdefault(key, {})["old" if match["old"] else "new"] = Path(parent) / entry
    claims = [Path(parent) / e for e in entries if not e.startswith(".")]
    swept = []
    for (name, pid), found in sorted(groups.items()):
        out = Path(parent) / name
        new, old = found.get("new"), found.get("old")
        present = [f for f in (new, old) if f is not None]
        if not all(_platoonlabs(f) for f in present) or not _writer_gone(pid, present):
            continue
        try:
            lock = Lock.acquire(lock_path(out), None, patient=False)
        except (Held, OSError):
            continue  # a live run of the locks' protocol is on NAME
        try:
            keep = new if new is not None and _indexed(new) else old  # complete results, else the replaced folder
            if keep is not None and (not os.path.lexists(out) or _empty_claim(out, pid)):
                if os.path.lexists(out):  # cut between removing its claim's owner file and the rename
                    (out / OWNER).unlink(missing_ok=True)
                    out.rmdir()
                os.rename(keep, out)
            for folder in present:
                if os.path.lexists(folder):
                    _remove(folder)
            swept.append(out)
        finally:
            lock.release()
    for claim in claims:  # NAME holding only a dead writer's owner file
        owner = _owner(claim) if claim.is_dir() and not claim.is_symlink() else None
        if owner is None or not isinstance(owner.get("pid"), int) or set(os.listdir(claim)) != {OWNER}:
            continue
        if not _writer_gone(owner["pid"], [claim]):
            continue
        try:
            lock = Lock.acquire(lock_path(claim), None, patient=False)
        except (Held, OSError):
            continue
        try:
            (claim / OWNER).unlink(missing_ok=True)
            claim.rmdir()
            swept.append(claim)
        except OSError:
            pass
        finally:
            lock.release()
    return swept
