"""The kernels' machine code is dropped when a source it was compiled from changed, in the
package's __pycache__ or under NUMBA_CACHE_DIR (core/jit.py)."""

import os
import subprocess
import sys
from pathlib import Path

IMPORT = "import platoonlab.core.jit as j; print(j._cache_dirs()[0])"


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


# Three latency draws of one link through engine/compiled/draws.py's ``_fill``, which inlines
# core/pcg64.py's ``draw``: uniform latencies of 0-1 s on a 1e-6 s step, so each delay in
# steps shows its uniform.
DRAWS = """
import numpy as np
from platoonlab.engine.compiled.draws import _fill
from platoonlab.core.pcg64 import pcg64_states
one = lambda x, t=np.int64: np.array([x], t)
states = pcg64_states([7], [(1,)])[None]
out = np.zeros((1, 3, 1), np.int64)
_fill(0, 1, 0, 3, 1, one(0), np.array([0, 1]), one(0, np.uint64), one(False, np.bool_), one(True, np.bool_),
      one(0.0, float), one(0.0, float), one(1.0, float), 1e-6, states.copy(), states, out)
print(out.ravel().tolist())
"""


def test_an_edit_of_a_module_a_kernel_calls_into_is_compiled(tmp_path):
    """The fault this guards against: draws.py's ``_fill`` (cached) kept returning its cached
    numbers after pcg64.py's ``draw``, which it inlines, was edited to return 0."""
    import shutil

    import platoonlab

    copy = tmp_path / "src" / "platoonlab"
    shutil.copytree(Path(platoonlab.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(copy.parent)

    def draws() -> list[float]:
        done = subprocess.run([sys.executable, "-c", DRAWS], env=env, capture_output=True, text=True, check=True)
        return eval(done.stdout)

    first = draws()
    assert draws() == first and all(0 < d <= 1e6 for d in first) and len(set(first)) == 3  # cached, loaded
    assert any((copy / "engine" / "compiled" / "__pycache__").glob("draws._fill-*.nbi"))
    source = copy / "core" / "pcg64.py"
    text = source.read_text()
    edited = text.replace("return s_hi, s_lo, float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)",
                          "return s_hi, s_lo, 0.0")
    assert edited != text
    source.write_text(edited)
    assert draws() == [0, 0, 0]
    source.write_text(text)
    assert draws() == first


def test_a_component_module_outside_the_package_is_part_of_the_key(tmp_path):
    """A kernel specialized for a component's data tuple is keyed on that component's
    module too: an edit of the component is compiled, and the package's entries stay."""
    module = tmp_path / "mylaw.py"
    program = ("import numpy as np, mylaw; from platoonlab.core.jit import kernel\n"
               "@kernel\ndef apply(data, x):\n    return mylaw.gain(data, x)\n"
               "print(apply(mylaw.Data(2.0), 3.0))\n")
    (tmp_path / "main.py").write_text(program)
    law = ("from collections import namedtuple\nfrom platoonlab.core.jit import part\n"
           "Data = namedtuple('Data', 'k')\n@part\ndef gain(data, x):\n    return data.k * x{}\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def value() -> float:
        done = subprocess.run([sys.executable, str(tmp_path / "main.py")], env=env, capture_output=True, text=True,
                              check=True, cwd=tmp_path)
        return float(done.stdout)

    module.write_text(law.format(""))
    assert value() == 6.0 and value() == 6.0
    module.write_text(law.format(" + 1.0"))
    assert value() == 7.0
