"""Exclusive claims by OS locks (``flock``): held while the process lives, released by the
kernel when it dies however it dies (SIGKILL, the OOM killer), so that no pid, start time
or host has to be trusted to tell a live claim from an abandoned one.

    lock = Lock.acquire(path, note)   # None: another process holds it
    ...
    lock.release()                    # removes the lock file, then unlocks

A lock file is removed only by the process holding its lock. Whoever acquires it checks,
after locking, that the path still names the file it locked (it may have been removed in
between by the last holder) and starts again if not: of any number of processes, exactly
one holds the lock of a path at a time (the classic flock-and-stat protocol).
"""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path

from ..core.signals import signals_deferred

#: A process that has just taken a lock writes its note within microseconds; a sweeper holds
#: a lock without a note for as long as it takes to remove a dead run's leftovers.
_NOTELESS_WAIT = 2.0  # [s]


def _same_file(fd: int, path: Path) -> bool:
    try:
        st = os.stat(path, follow_symlinks=False)
    except OSError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def _note_of(fd: int) -> dict | None:
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
        note = json.loads(text) if text.strip() else None
    except (OSError, ValueError):
        return None
    return note if isinstance(note, dict) else None


class Held(Exception):
    """The lock is held by another process (``note``: what it wrote, None if nothing yet)."""

    def __init__(self, note: dict | None):
        super().__init__(note)
        self.note = note


class Lock:
    """The exclusive lock of one file path, held until :meth:`release` or the process's end."""

    def __init__(self, path: Path, fd: int):
        self.path = path
        self._fd = fd

    @classmethod
    def acquire(cls, path: Path, note: dict | None = None, patient: bool = True, create: bool = True) -> "Lock":
        """Take the lock of ``path`` (creating the file unless ``create`` is False) or raise
        :class:`Held` at once; a ``patient`` caller waits up to ~2 s while the holder has
        written no note (a sweeper at work, or a holder in its first microseconds)."""
        path = Path(path)
        deadline = time.monotonic() + (_NOTELESS_WAIT if patient else 0.0)
        flags = os.O_RDWR | os.O_CLOEXEC | os.O_NOFOLLOW | (os.O_CREAT if create else 0)
        while True:
            fd = os.open(path, flags, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _note_of(fd)
                os.close(fd)
                if holder is not None or time.monotonic() >= deadline:
                    raise Held(holder) from None
                time.sleep(0.02)
                continue
            except BaseException:
                os.close(fd)
                raise
            if not _same_file(fd, path):  # removed by its last holder after we opened it
                os.close(fd)
                if not create:
                    raise FileNotFoundError(2, "No such file or directory", str(path))
                continue
            os.ftruncate(fd, 0)
            if note is not None:
                os.pwrite(fd, (json.dumps(note) + "\n").encode("utf-8"), 0)
            return cls(path, fd)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is None:
            return
        with signals_deferred():
            try:
                if _same_file(self._fd, self.path):
                    os.unlink(self.path)
            except OSError:
                pass
            os.close(self._fd)
            self._fd = None


def is_held(path: Path) -> bool:
    """Is the lock of ``path`` held by a live process? (False when there is no such file.)"""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False
