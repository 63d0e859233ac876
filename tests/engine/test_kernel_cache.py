"""The kernels' machine code is dropped when a source it was compiled from changed, in the
package's __pycache__ or under NUMBA_CACHE_DIR (core/compiled/_jit.py)."""

import os
import subprocess
import sys
from pathlib import Path

IMPORT = "import platoonlab.core.compiled._jit as j; print(j._cache_dirs()[0])"


def cache_dir_of(env: dict) -> Path:
    done = subprocess.run([sys.executable, "-c", IMPORT], env=env, capture_output=True, text=True, check=True)
    return Path(done.stdout.strip())


def test_stale_machine_code_under_numba_cache_dir_is_dropped(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    cache = cache_dir_of(env)
    assert tmp_path in cache.parents and (cache / "kernel-sources.sha256").is_file()
    stale = cache / "loop.run_block-67.py311.nbi"
    stale.write_bytes(b"compiled from other sources")
    cache_dir_of(env)  # same sources: the cache is kept
    assert stale.exists()
    (cache / "kernel-sources.sha256").write_text("the digest of other sources")
    cache_dir_of(env)
    assert not stale.exists() and (cache / "kernel-sources.sha256").read_text() != "the digest of other sources"
