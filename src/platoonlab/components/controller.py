"""The controller contract: a law written once, as a kernel, that the engine compiles.

A controller component is a subclass of :class:`KernelController`. It declares

- ``name``: the scenario's ``controller.type`` (``type = "python"`` with ``entry =
  "module:Class"`` names it directly); ``summary``: one line for ``platoonlab list``;
- ``Params``: a pydantic model of its parameters (``controller.params`` in the scenario,
  validated by it: a bad value exits 2 naming ``controller.params.<field>``);
- ``Constants`` and ``State``: two namedtuple classes, defined at the top level of the
  component's module under their own names (the compiled code refers to them by name).
  ``Constants`` holds what the law reads and never changes (floats, ints, arrays);
  ``State`` what it keeps from one step to the next, every field an array whose first
  axis is the run (B, ...): the engine hands the kernel one run's slices;
- optionally ``link_reads``: which per-link inputs of StepInputs it reads, a subset of
  :data:`LINK_INPUTS` (default: all). The engine keeps only those up to date: a law that
  declares it reads no ``own_state`` saves a copy of four fields per link and step, one that
  reads no ``age`` its computation on the steps it is not recorded (the conformance check
  verifies the declaration: the commands do not change when the others are garbage);
- ``command(c, s, io, u)``: the law, Numba-compatible (no allocation, no Python objects):
  ``c`` the constants, ``s`` the run's state, ``io`` the step's :data:`~platoonlab.core.inputs.StepInputs`, and
  ``u`` (N,) the commands to write for vehicles 1..N-1 [m/s^2] (the leader's, u[0], is the
  engine's);
- optionally ``record(c, s, io, links_out, vehicles_out)``: the values named by
  ``link_records`` (rows of links_out, (Q, E)) and ``vehicle_records`` (rows of
  vehicles_out, (P, N)) at a recorded step.

The same kernels run in two ways: compiled into the tick (the default; one machine code
per component, cached on disk and keyed on the component's source) and, on the numpy
engine (``simulation.engine = "numpy"``), as plain Python, run by run: the way to debug a
law with print() or pdb. Both give the same numbers.
"""

from __future__ import annotations

import sys
from collections import namedtuple
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from ..core.inputs import StepInputs, state_of_run

#: Fields of the link copies and of ``state`` (core.history).
POSITION, SPEED, ACCELERATION, CONTROL = range(4)
#: The per-link inputs of StepInputs the engine computes per step, for a law that reads them.
LINK_INPUTS = frozenset({"sender_state", "own_state", "age"})


@dataclass(frozen=True)
class ControllerContext:
    """What a controller is built from besides its parameters."""

    links: Any  # platoonlab.network.topology.Links
    vehicles: Any  # platoonlab.vehicles.dynamics.VehicleParams
    dt: float  # [s]
    d_const: np.ndarray  # (E,) [m], see StepInputs
    d_speed: np.ndarray  # (E,) [s]
    spacing: Any  # the scenario's SpacingPolicy, or None


class KernelController:
    """Base of every controller written as a kernel (module docstring)."""

    name: ClassVar[str]
    summary: ClassVar[str] = ""
    Params: ClassVar[type[BaseModel]]
    Constants: ClassVar[type]
    State: ClassVar[type]
    #: Whether it reads the scenario's [spacing] (d_const, d_speed); False: it defines its own.
    uses_spacing: ClassVar[bool] = True
    needs_radar: ClassVar[bool] = False
    link_reads: ClassVar[frozenset[str]] = LINK_INPUTS
    link_records: ClassVar[tuple[str, ...]] = ()
    vehicle_records: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: BaseModel, context: ControllerContext):
        unknown = set(self.link_reads) - LINK_INPUTS
        if unknown:
            raise TypeError(f"{type(self).__name__}.link_reads names {sorted(unknown)}: the per-link inputs are "
                            f"{sorted(LINK_INPUTS)}")
        self.params = params
        self.context = context
        self.links = context.links
        self.dt = context.dt

    # ------------------------------------------------------------ what a subclass writes
    def constants(self) -> tuple:
        """The law's ``Constants``, from ``self.params`` and ``self.context``."""
        raise NotImplementedError

    def initial_state(self, n_runs: int) -> tuple:
        """The law's ``State`` at step 0 of every run (each field (B, ...))."""
        return self.State()

    @staticmethod
    def command(c, s, io, u):  # pragma: no cover - the contract's signature
        raise NotImplementedError

    @staticmethod
    def record(c, s, io, links_out, vehicles_out):
        pass

    def linear_form(self, speed: float):
        """Optional: the law linearized around the equilibrium at ``speed`` [m/s], a
        :class:`platoonlab.analysis.linear_form.LinearForm` (the coefficients of eq. (1) there);
        ``platoonlab tune`` tunes a component that returns one. None: no linear form."""
        return None

    # ------------------------------------------------------------ what the engine uses
    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        """Desired bumper gap [m] of followers at ``speed``, for the spacing-error metrics:
        the scenario's spacing policy (a law with its own spacing overrides this)."""
        return self.context.spacing.desired_gap(speed)

    def kernel_context(self) -> dict:
        """The per-link and per-vehicle arrays of StepInputs that do not change in a run."""
        ctx, links = self.context, self.links
        leader_link = np.full(links.n, -1, np.int64)
        front_link = np.full(links.n, -1, np.int64)
        leader_link[links.receiver[links.sender == 0]] = np.flatnonzero(links.sender == 0)
        front = links.sender == links.receiver - 1
        front_link[links.receiver[front]] = np.flatnonzero(front)
        veh = ctx.vehicles
        owned = np.ascontiguousarray
        return dict(sender=owned(links.sender, np.uint64), receiver=owned(links.receiver, np.uint64),
                    weight=owned(links.weight, float), d_const=owned(ctx.d_const, float),
                    d_speed=owned(ctx.d_speed, float), leader_link=leader_link, front_link=front_link,
                    length=owned(veh.length, float), lag=owned(veh.lag, float), u_min=owned(veh.u_min, float),
                    u_max=owned(veh.u_max, float))

    def kernel_data(self, n_runs: int) -> tuple[tuple, tuple]:
        """(constants, initial state) as the compiled tick takes them: arrays C-contiguous
        and writable (a read-only array is another Numba type, and slower)."""
        return _owned_tuple(self.constants()), _owned_tuple(self.initial_state(n_runs), runs=n_runs)

    # The numpy engine's controller protocol (engine/numpy_loop.py): the same kernels, uncompiled,
    # run by run.
    def init(self, n_runs: int):
        constants, state = self.kernel_data(n_runs)
        self._constants = constants
        self._context_arrays = self.kernel_context()
        self._last_inputs: list = []
        self._records = None
        return state

    def step(self, view, sensors, state):
        n_runs = sensors.own.shape[0]
        u = np.zeros((n_runs, self.links.n))
        command = type(self).command
        self._last_inputs = []
        self._records = None  # this step's, made when asked for
        for b in range(n_runs):
            io = _inputs_of_run(self, b, view, sensors)
            command(self._constants, state_of_run(state, b), io, u[b])
            self._last_inputs.append(io)
        return u, state

    def link_values(self, state) -> np.ndarray:
        """(Q, B, E) of ``link_records`` at this step (numpy engine)."""
        return self._recorded(state)[0]

    def vehicle_values(self, state) -> np.ndarray:
        """(P, B, N) of ``vehicle_records`` at this step (numpy engine)."""
        return self._recorded(state)[1]

    def _recorded(self, state):
        """(link records, vehicle records) of this step: ``record`` once per run and step,
        whichever of the two the engine asks for first."""
        if self._records is None:
            n_runs, E, N = len(self._last_inputs), self.links.size, self.links.n
            links_out = np.zeros((len(self.link_records), n_runs, E))
            vehicles_out = np.zeros((len(self.vehicle_records), n_runs, N))
            record = type(self).record
            for b, io in enumerate(self._last_inputs):
                record(self._constants, state_of_run(state, b), io, links_out[:, b], vehicles_out[:, b])
            self._records = links_out, vehicles_out
        return self._records


def _inputs_of_run(controller: KernelController, b: int, view, sensors) -> tuple:
    """StepInputs of run b from the numpy engine's link view (F, B, E) and sensors (B, N, ...)."""
    dt = controller.dt
    reads = controller.link_reads
    # An input the law declares it does not read is NaN here: the compiled engine does not
    # keep it up to date, so a law that reads it anyway shows it on both engines.
    return StepInputs(k=int(round(sensors.time / dt)), t=sensors.time, dt=dt, state=sensors.own[b],
                      sender_state=_declared(view.sender[:, b].T, "sender_state" in reads),
                      own_state=_declared(view.own[:, b].T, "own_state" in reads),
                      age=_declared(np.asarray(view.age)[b], "age" in reads),
                      gap=sensors.gap[b], rel_speed=sensors.rel_speed[b], **controller._context_arrays)


def _declared(values, read: bool) -> np.ndarray:
    values = np.ascontiguousarray(values)
    return values if read else np.full_like(values, np.nan)


def _owned_tuple(values: tuple, runs: int | None = None) -> tuple:
    """The tuple with its arrays copied C-contiguous and writable (floats and ints kept)."""
    fields = []
    for name, value in zip(values._fields, values):
        if isinstance(value, (np.ndarray, list, tuple)):
            value = np.array(value, copy=True, order="C")
            if runs is not None and (value.ndim == 0 or value.shape[0] != runs):
                raise ValueError(f"{type(values).__name__}.{name}: every State field has the run axis first "
                                 f"({runs} runs), got shape {value.shape}")
        elif runs is not None:
            raise ValueError(f"{type(values).__name__}.{name}: every State field is an array (B, ...)")
        fields.append(value)
    return type(values)(*fields)


def check_named_at_top_level(cls: type, what: str) -> None:
    """A namedtuple class the compiled code refers to must be found under its own name."""
    module = sys.modules.get(cls.__module__)
    if getattr(module, cls.__qualname__, None) is not cls:
        raise TypeError(f"{what}: the namedtuple class {cls.__qualname__!r} must be defined at the top level of "
                        f"{cls.__module__} under that name (e.g. {cls.__qualname__} = namedtuple("
                        f"{cls.__qualname__!r}, ...))")
