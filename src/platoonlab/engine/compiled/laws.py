"""The compiled tick's slot for controller components (components/controller.py).

A component's kernels are chosen at compile time by the class of its ``Constants``
tuple: :func:`command` and :func:`record` are Numba overloads that look the class up in
:data:`_COMPONENTS` and call the component's own functions. One machine code per
component, cached on disk apart from the built-ins' (driver.py); the cache entry is keyed
on the component module's source (``core.jit.SourceKeyedCache``), so an edited law is
compiled again.

``Law`` carries, for every run, the component's constants and state, the per-link and
per-vehicle arrays of :class:`~platoonlab.core.inputs.StepInputs`, and the radar's
scratch and noise, measured by the PLEXE kernels' radar (plexe.radar).

The tick calls :func:`of_run`, :func:`step` and :func:`record_step`, and they call the
component's functions: all compiled always-inlined by LLVM (``core.jit.AlwaysInlined``), none
inlined at Numba's IR level. Inlined there (``@part``, or a one-line overload wrapper),
``step`` wrote out of bounds under ``NUMBA_BOUNDSCHECK=1`` (the next run sliced one run's
arrays again); the cause is not found (Numba 0.68).
"""

from __future__ import annotations

from collections import namedtuple

import numba
from numba.extending import overload

from ...core.inputs import StepInputs, state_of_run
from ...control import plexe_kernels
from ...core.jit import AlwaysInlined, part

# The slot's functions and the component's own: called (module docstring), and not cached
# on their own: their signatures name the component's classes, which the shared index
# files of other processes could not unpickle; the tick's machine code, cached apart per
# component (driver.py), holds them. LLVM always inlines them (core.jit.AlwaysInlined).
_called = numba.njit(nogil=True, error_model="numpy", _nrt=False, pipeline_class=AlwaysInlined)

# constants, state (each field (B, ...)), the context below (reads_own, reads_age: whether
# the law reads StepInputs.own_state and .age, its link_reads: the tick keeps only those); for the radar (plexe.radar):
# gap and rel_speed (B, N) scratch, gap_noise / speed_noise (B, L, N-1) standard normals of
# the block (L = 0: none), their deviations, the vehicle lengths.
Law = namedtuple("Law", "constants state context gap rel_speed gap_noise speed_noise gap_std speed_std length")
LawContext = namedtuple("LawContext", "sender receiver weight d_const d_speed leader_link front_link length lag "
                                      "u_min u_max needs_radar reads_own reads_age")

#: Constants class -> the component class whose kernels it selects.
_COMPONENTS: dict[type, type] = {}
_COMPILED: dict[tuple[type, str], object] = {}


def register(component: type) -> None:
    """Make ``component``'s kernels the ones its Constants class selects."""
    known = _COMPONENTS.get(component.Constants)
    if known is not None and known is not component:
        raise TypeError(f"{component.__name__} and {known.__name__} share the Constants class "
                        f"{component.Constants.__qualname__}: each component needs its own")
    _COMPONENTS[component.Constants] = component


def _compiled(constants_type, name: str):
    cls = constants_type.instance_class
    component = _COMPONENTS.get(cls)
    if component is None:
        raise TypeError(f"no controller component registered for {cls.__qualname__}")
    key = (cls, name)
    if key not in _COMPILED:
        _COMPILED[key] = _called(getattr(component, name))
    return _COMPILED[key]


# Parameter names below are the tick's nowhere (see the note above ``inputs``).
def command(law_constants, law_state, law_inputs, law_out):
    """The component's ``command`` (uncompiled: looked up and called as Python)."""
    _COMPONENTS[type(law_constants)].command(law_constants, law_state, law_inputs, law_out)


def record(law_constants, law_state, law_inputs, links_out, vehicles_out):
    _COMPONENTS[type(law_constants)].record(law_constants, law_state, law_inputs, links_out, vehicles_out)


@overload(command, inline="always")
def _command(law_constants, law_state, law_inputs, law_out):
    law = _compiled(law_constants, "command")

    def impl(law_constants, law_state, law_inputs, law_out):
        law(law_constants, law_state, law_inputs, law_out)
    return impl


@overload(record, inline="always")
def _record(law_constants, law_state, law_inputs, links_out, vehicles_out):
    law = _compiled(law_constants, "record")

    def impl(law_constants, law_state, law_inputs, links_out, vehicles_out):
        law(law_constants, law_state, law_inputs, links_out, vehicles_out)
    return impl


_SLICERS: dict[type, object] = {}


def _slicer(cls: type):
    """A compiled function State -> its run b's slices, written for the fields of ``cls``."""
    if cls not in _SLICERS:
        fields = ", ".join(f"s.{name}[b]" for name in cls._fields)
        namespace = {"cls": cls}
        exec(f"def slice_state(s, b):\n    return cls({fields})\n", namespace)
        _SLICERS[cls] = _called(namespace["slice_state"])
    return _SLICERS[cls]


@overload(state_of_run)  # core.inputs.state_of_run, compiled
def _state_of_run(s, b):
    slicer = _slicer(s.instance_class)

    def impl(s, b):
        return slicer(s, b)
    return impl


@_called
def of_run(law, b):
    return Law(law.constants, state_of_run(law.state, b), law.context, law.gap[b], law.rel_speed[b],
               law.gap_noise[b], law.speed_noise[b], law.gap_std, law.speed_std, law.length)


@part
def inputs(law_run, link_view, now, k_step, step_length):
    ctx = law_run.context
    return StepInputs(k_step, k_step * step_length, step_length, now, link_view.sender, link_view.own,
                      link_view.age, ctx.sender, ctx.receiver, ctx.weight, ctx.d_const, ctx.d_speed,
                      ctx.leader_link, ctx.front_link, law_run.gap, law_run.rel_speed, ctx.length, ctx.lag,
                      ctx.u_min, ctx.u_max)


@_called
def step(law_run, link_view, now, k_step, step_in_block, step_length, commands):
    """The law's commands for one step of one run (commands[0] is the engine's)."""
    if law_run.context.needs_radar:
        plexe_kernels.radar(law_run, now, step_in_block)
    commands[0] = 0.0
    command(law_run.constants, law_run.state, inputs(law_run, link_view, now, k_step, step_length), commands)


@_called
def record_step(law_run, link_view, now, k_step, step_length, record_row, link_records, vehicle_records):
    record(law_run.constants, law_run.state, inputs(law_run, link_view, now, k_step, step_length),
           link_records[record_row], vehicle_records[record_row])
