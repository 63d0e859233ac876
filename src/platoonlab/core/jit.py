"""The one way kernels are compiled, and the scalar numpy semantics they rely on.

- ``cache=True``: machine code is kept in ``__pycache__`` next to these sources, so only
  the first process on a machine compiles; each entry is keyed on the sources it was
  compiled from (:class:`SourceKeyedCache`).
- ``nogil=True``: the runs of a batch go to threads.
- ``error_model="numpy"``: x / 0 gives inf or nan as in numpy instead of raising.
- No fastmath: every operation rounds as IEEE-754 (and numpy) does, with no
  reassociation and no fused multiply-adds.
- ``_nrt=False``: no reference counting. The kernels allocate nothing (every array is
  made and kept alive by the Python driver for the length of the call), and the atomic
  increments that Numba otherwise emits for every array handed to a part of the tick
  cost more than the tick's arithmetic (measured: 4-7x the run time).
- ``part``: a piece of the tick, inlined into the loop at Numba's IR level; as a call
  each would receive every array of its tuples as separate arguments, every step.
- ``AlwaysInlined``: a called function that LLVM inlines wherever it is called (the
  components' slot, laws.py), with the meaning of the code kept, which Numba's IR
  inlining did not always do there.
"""

from __future__ import annotations

import hashlib
import sys
from functools import lru_cache
from pathlib import Path

import numba
from numba.core import types
from numba.core.caching import FunctionCache
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import LoweringPass, register_pass

from . import scalar

_PACKAGE = Path(__file__).resolve().parents[1]


@lru_cache(maxsize=None)
def package_digest() -> str:
    """SHA-256 of every Python source of the package: a kernel's machine code is valid
    only for the sources it was compiled from, and a kernel compiles in what it calls
    from other files (parts, constants), which Numba's own check (each function's file
    alone) does not see: an edit of core/pcg64.py's ``draw`` left ``fill_uniforms``
    returning the old numbers."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


@lru_cache(maxsize=None)
def _module_digest(module: str) -> str:
    """SHA-256 of a module outside the package (a component's kernels), "" if it has no file."""
    path = getattr(sys.modules.get(module), "__file__", None)
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path else ""
    except OSError:
        return ""


def _foreign_modules(ty, found: set[str]) -> set[str]:
    """Modules outside the package whose classes name the types in ``ty``: a component's
    data tuple, whose class picks (and so compiles in) the component's kernels."""
    cls = getattr(ty, "instance_class", None)
    module = getattr(cls, "__module__", "") or ""
    if cls is not None and module != "builtins" and module.split(".")[0] != "platoonlab":
        found.add(module)
    if isinstance(ty, types.BaseTuple):
        for member in ty.types:
            _foreign_modules(member, found)
    return found


class SourceKeyedCache(FunctionCache):
    """Numba's on-disk cache, each entry keyed also on the sources it was compiled from: the
    package's, and those of any component module whose classes appear in the signature. An
    entry of other sources is never loaded; it is compiled again and stored beside it."""

    def _index_key(self, sig, codegen):
        found: set[str] = set()
        for ty in sig:
            _foreign_modules(ty, found)
        foreign = sorted(found)
        sources = (package_digest(), tuple((m, _module_digest(m)) for m in foreign))
        return (*super()._index_key(sig, codegen), sources)


class SeparateIndexCache(SourceKeyedCache):
    """A SourceKeyedCache with an index file of its own (``tag`` in its name): the entries of
    a component's specialization, whose keys name the component's classes, stay out of the
    index every other process loads (unpickling them needs the component's module)."""

    def __init__(self, py_func, tag: str):
        super().__init__(py_func)
        from numba.core.caching import IndexDataCacheFile

        self._cache_file = IndexDataCacheFile(cache_path=self._cache_path,
                                              filename_base=f"{self._impl.filename_base}-{tag}",
                                              source_stamp=self._impl.locator.get_source_stamp())


_SEPARATE: dict[tuple, object] = {}


def separately_cached(dispatcher, tag: str):
    """The kernel ``dispatcher`` again, compiled and cached apart under ``tag`` (e.g. a
    component's module and class): one dispatcher per (kernel, tag) in a process."""
    key = (dispatcher.py_func, tag)
    if key not in _SEPARATE:
        copy = numba.njit(**_OPTIONS)(dispatcher.py_func)
        if hasattr(copy, "py_func"):
            copy._cache = SeparateIndexCache(copy.py_func, "".join(c if c.isalnum() else "_" for c in tag))
        _SEPARATE[key] = copy
    return _SEPARATE[key]


def _keyed(dispatcher):
    if hasattr(dispatcher, "py_func"):  # not under NUMBA_DISABLE_JIT (the kernels run as Python)
        dispatcher._cache = SourceKeyedCache(dispatcher.py_func)
    return dispatcher


def _cache_dirs() -> list[Path]:
    """Where Numba keeps the package's machine code: ``__pycache__`` beside the sources,
    or their folders under ``NUMBA_CACHE_DIR`` when that is set."""
    folders = sorted({p.parent for p in _PACKAGE.rglob("*.py")})
    if numba.config.CACHE_DIR:
        from numba.core.caching import UserProvidedCacheLocator

        return [Path(numba.config.CACHE_DIR) / UserProvidedCacheLocator.get_suitable_cache_subpath(str(f / "x.py"))
                for f in folders]
    return [f / "__pycache__" for f in folders]


def _drop_stale_cache() -> None:
    """Delete the package's cached machine code when its sources changed. Entries of other
    sources are never loaded (SourceKeyedCache); this only keeps them from piling up."""
    digest = package_digest()
    caches = _cache_dirs()
    stamp = caches[0] / "kernel-sources.sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return
        for cache in caches:
            for old in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                old.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: its sources do not change either
        pass


_drop_stale_cache()

_OPTIONS = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)


def kernel(fn):
    """A compiled function of the tick (module docstring)."""
    return _keyed(numba.njit(**_OPTIONS)(fn))


def part(fn):
    """A piece of the tick, inlined into its caller (module docstring)."""
    return _keyed(numba.njit(**_OPTIONS, inline="always")(fn))


maximum = kernel(scalar.maximum)
minimum = kernel(scalar.minimum)
round_half_even = kernel(scalar.round_half_even)


@register_pass(mutates_CFG=False, analysis_only=True)
class _MarkAlwaysInline(LoweringPass):
    """Give the compiled function LLVM's ``alwaysinline``: set on the library's final module,
    it holds where a caller links the library in. Without it LLVM called a component's law
    it judged too large, at ~400 ns a step: StepInputs' ~15 arrays were passed field by
    field (the IDM example ran at 2.6x the built-in CACC's time; 1.1x inlined)."""

    _name = "platoonlab_mark_always_inline"

    def __init__(self):  # abstract in Numba's pass classes
        LoweringPass.__init__(self)

    def run_pass(self, state):
        name = state.cr.fndesc.mangled_name  # the compile result, made by the pass before
        for function in state.library._final_module.functions:
            if function.name == name:
                function.add_function_attribute("alwaysinline")
        return False


class AlwaysInlined(CompilerBase):
    """Numba's nopython pipeline, its function marked always-inlined by LLVM (above)."""

    def define_pipelines(self):
        pipeline = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pipeline.add_pass(_MarkAlwaysInline, "mark the function always-inlined by LLVM")
        pipeline.finalize()
        return [pipeline]
