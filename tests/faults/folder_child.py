"""A process that writes a folder with run/folders.py and signals itself at one step of the
protocol (tests/faults/test_folder_protocol.py starts it). Usage:

    python folder_child.py OUT STEP SIGNAL [fallback]

STEP: claimed (lock held, no partial yet), writing (files in the partial), indexed (the
partial complete, not in place), swapped (the exchange done, the old folder not removed),
first-rename / second-rename (the two renames of the fallback), released (in place, the
lock being released). ``fallback``: as on a file system without renameat2.
Exit code 130 on KeyboardInterrupt, 0 when it ran through.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

from platoonlab.run import folders, locks

out, step, signum = Path(sys.argv[1]), sys.argv[2], getattr(signal, sys.argv[3])
fallback = "fallback" in sys.argv[4:]


def hit(name: str) -> None:
    if name == step:
        os.kill(os.getpid(), signum)


real_exchange, real_rename, real_put, real_index = folders.exchange, os.rename, folders._put_in_place, \
    folders._write_index
real_release = locks.Lock.release


def exchange(a, b):
    if fallback:
        return False
    done = real_exchange(a, b)
    hit("swapped")
    return done


def rename(src, dst):
    real_rename(src, dst)
    if Path(dst) == folders.old_path(out):
        hit("first-rename")
    elif Path(dst) == out and Path(src) == folders.partial_path(out):
        hit("second-rename")


def release(self):
    if self.path == folders.lock_path(out):
        hit("released")
    real_release(self)


def write_index(folder):
    real_index(folder)
    hit("indexed")


folders.exchange, folders._write_index, locks.Lock.release = exchange, write_index, release
os.rename = rename
signal.signal(signal.SIGTERM, signal.default_int_handler)
try:
    with folders.atomic_folder(out, force=True) as tmp:
        hit("claimed")
        (tmp / "result.txt").write_text(f"new {os.getpid()}\n")
        (tmp / "plots").mkdir()
        (tmp / "plots" / "a.png").write_bytes(b"x" * 1000)
        hit("writing")
except KeyboardInterrupt:
    sys.exit(130)
