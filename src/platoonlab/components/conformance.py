"""A conformance check for controller components, as Gymnasium's env checker is for
environments: run a component's kernel on random inputs of a small platoon and verify the
contract of docs/extending.md.

- it builds from its default parameters on a platoon it accepts (L-P-F, else P-F, else BR);
- ``command`` writes a finite command for every follower and reads only what StepInputs
  holds: it changes none of its inputs, its constants, nor the leader's command;
- it reads only the per-link inputs it declares (``link_reads``): with the others NaN it
  gives the same commands;
- it is deterministic: the same inputs and state give the same commands and the same new
  state, and a State it keeps is the one it is given (run by run);
- compiled, it gives the numbers of its Python run, to the last bit;
- ``record`` fills the rows it declares with finite values.
"""

from __future__ import annotations

import numpy as np

from ..core.inputs import state_of_run
from .controller import LINK_INPUTS, ControllerContext, KernelController

TOPOLOGIES = ("lpf", "pf", "br")


def _platoon(cls: type[KernelController], n: int = 5):
    from ..control.spacing import SpacingPolicy
    from ..network.topology import Links, adjacency
    from ..vehicles.dynamics import VehicleParams

    vehicles = VehicleParams(lag=np.linspace(0.4, 0.6, n), length=np.full(n, 4.0), u_min=np.full(n, -6.0),
                             u_max=np.full(n, 2.5), body=None)
    spacing = SpacingPolicy(standstill=5.0, headway=0.5)
    problems = []
    for topology in TOPOLOGIES:
        links = Links.from_adjacency(adjacency(topology, n, 1.0, None))
        d_const, d_speed = spacing.link_terms(links, vehicles.length)
        context = ControllerContext(links=links, vehicles=vehicles, dt=0.01, d_const=d_const, d_speed=d_speed,
                                    spacing=spacing if cls.uses_spacing else None)
        try:
            return cls(cls.Params(), context)
        except ValueError as exc:
            problems.append(f"{topology}: {exc}")
    raise AssertionError(f"{cls.__name__} accepts none of {TOPOLOGIES} with its default params: {problems}")


def _inputs(law: KernelController, rng: np.random.Generator):
    from ..core.inputs import StepInputs

    links, n = law.links, law.links.n
    E = links.size
    state = np.zeros((n, 4))
    state[:, 0] = -np.cumsum(np.full(n, 12.0)) + 12.0 + rng.normal(0, 0.5, n)
    state[:, 1] = rng.uniform(15.0, 25.0, n)
    state[:, 2:] = rng.normal(0, 0.5, (n, 2))
    sender = state[links.sender] + rng.normal(0, 0.2, (E, 4))
    own = state[links.receiver] + rng.normal(0, 0.2, (E, 4))
    gap = np.full(n, np.inf)
    gap[1:] = state[:-1, 0] - state[1:, 0] - law.context.vehicles.length[:-1]
    rel = np.zeros(n)
    rel[1:] = state[:-1, 1] - state[1:, 1]
    return StepInputs(k=7, t=0.07, dt=law.dt, state=state, sender_state=sender, own_state=own,
                      age=rng.uniform(0.0, 0.3, E), gap=gap, rel_speed=rel, **law.kernel_context())


def _copy(values: tuple) -> tuple:
    return type(values)(*(v.copy() if isinstance(v, np.ndarray) else v for v in values))


def _same(a: tuple, b: tuple) -> bool:
    return all(np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y for x, y in zip(a, b))


def check_controller_component(cls: type[KernelController], seed: int = 0, compiled: bool = True) -> None:
    """Raise AssertionError naming the first rule ``cls`` breaks (module docstring)."""
    rng = np.random.default_rng(seed)
    law = _platoon(cls)
    constants, state = law.kernel_data(2)
    io = _inputs(law, rng)
    n = law.links.n
    before_io, before_constants, before_state = _copy(io), _copy(constants), _copy(state)

    def python_step(state_copy):
        u = np.full(n, -12345.0)
        cls.command(constants, state_of_run(state_copy, 1), io, u)
        return u

    state_a, state_b = _copy(state), _copy(state)
    u_a, u_b = python_step(state_a), python_step(state_b)
    assert u_a[0] == -12345.0, f"{cls.__name__}.command wrote the leader's command u[0] (the engine's)"
    assert np.all(np.isfinite(u_a[1:])), f"{cls.__name__}.command gave non-finite commands {u_a[1:]}"
    assert np.array_equal(u_a, u_b) and _same(state_a, state_b), f"{cls.__name__}.command is not deterministic"
    assert _same(io, before_io), f"{cls.__name__}.command changed its StepInputs"
    assert _same(constants, before_constants), f"{cls.__name__}.command changed its Constants"
    for field, (new, old) in zip(type(state)._fields, zip(state_a, before_state)):
        assert np.array_equal(new[0], old[0]), f"{cls.__name__}.command changed another run's State.{field}"
    for name in sorted(LINK_INPUTS - set(cls.link_reads)):  # one at a time, to name the one it reads
        u_declared = np.full(n, -12345.0)
        garbage = io._replace(**{name: np.full_like(getattr(io, name), np.nan)})
        cls.command(constants, state_of_run(_copy(state), 1), garbage, u_declared)
        assert np.array_equal(u_declared, u_a), f"{cls.__name__}.command reads {name}, which its link_reads leaves out"
    links_out = np.full((len(cls.link_records), law.links.size), np.nan)
    vehicles_out = np.full((len(cls.vehicle_records), n), np.nan)
    cls.record(constants, state_of_run(state_a, 1), io, links_out, vehicles_out)
    assert np.all(np.isfinite(links_out)) and np.all(np.isfinite(vehicles_out)), \
        f"{cls.__name__}.record left declared records unwritten or non-finite"
    if compiled:
        u_c, state_c = _compiled_step(cls, constants, _copy(state), io, n)
        assert np.array_equal(u_c[1:], u_a[1:]), (f"{cls.__name__}: compiled commands {u_c[1:]} differ from its "
                                                  f"Python run {u_a[1:]}")
        assert _same(state_c, state_a), f"{cls.__name__}: the compiled State differs from its Python run"


def _compiled_step(cls, constants, state, io, n):
    """The component's command through the tick's slot (engine/compiled/laws.py), compiled."""
    import numba

    from ..engine.compiled import laws

    laws.register(cls)

    @numba.njit(_nrt=False, error_model="numpy")
    def one(constants, state, io, u):
        laws.command(constants, laws.state_of_run(state, 1), io, u)

    u = np.full(n, -12345.0)
    one(constants, state, io, u)
    return u, state


def check_loss_component(cls, seed: int = 0) -> None:
    """A loss component's contract (components/loss.py): built from its default params on a
    small platoon, ``delivered`` gives a bool array of its draws' shape, leaves the draws as
    they were, and gives the same outcomes for the same draws and state."""
    from ..network.topology import Links, adjacency
    from .loss import LossContext

    links = Links.from_adjacency(adjacency("lpf", 5, 1.0, None))
    model = cls(cls.Params(), LossContext(links=links, dt=0.01, beacon_period=0.1))
    edges = np.arange(links.size)
    rng = np.random.default_rng(seed)
    uniforms = rng.random((7, 2, edges.size))
    t_gen = np.arange(7) * 0.1

    def outcome():
        state = model.initial_state(2, edges)
        draws = uniforms.copy()
        out = np.asarray(model.delivered(state, draws, t_gen, edges))
        assert np.array_equal(draws, uniforms), f"{cls.__name__}.delivered changed its uniform draws"
        return out

    first = outcome()
    assert first.dtype == bool and first.shape == uniforms.shape, (
        f"{cls.__name__}.delivered returned {first.dtype} {first.shape}: a bool array {uniforms.shape} "
        "(beacons, runs, links)")
    assert np.array_equal(first, outcome()), f"{cls.__name__}.delivered is not deterministic"
