"""Output folders that appear only when complete.

A folder is written under a hidden temporary name beside its destination and renamed
into place at the end, so an interrupted or failed run never leaves a folder that looks
finished (nor its temporary).
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from ..core.errors import InputError


@contextmanager
def atomic_folder(out_dir: Path, force: bool = False):
    """Yield a temporary folder; on success it replaces ``out_dir``, on failure it is removed."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not force:
        raise InputError("already exists (use --force to replace it)", field="--out", source=str(out_dir))
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
