"""A public conformance check for controllers (in the spirit of Gymnasium's env checker).

Every controller takes the link view (the information model of docs/architecture.md) and
its own state and returns the command of every vehicle. ``check_controller`` verifies the contract on random views:
shapes, finite output, no mutation of its inputs, determinism, and the capabilities the
controller declares (``linear = True`` means u is affine in the view and the sensors for
a fixed controller state).
"""

from __future__ import annotations

import numpy as np

from ..network.topology import Links
from ..network.view import LinkView
from .sensors import Sensors

FIELD_COUNT = 4


def random_view(links: Links, n_runs: int, rng: np.random.Generator) -> LinkView:
    shape = (FIELD_COUNT, n_runs, links.size)
    return LinkView(sender=rng.normal(size=shape), own=rng.normal(size=shape),
                    age=rng.uniform(0.0, 0.3, size=(n_runs, links.size)))


def random_sensors(n_vehicles: int, n_runs: int, rng: np.random.Generator) -> Sensors:
    own = rng.normal(size=(n_runs, n_vehicles, FIELD_COUNT))
    own[..., 1] = rng.uniform(0.0, 30.0, size=(n_runs, n_vehicles))  # speeds are >= 0
    gap = rng.uniform(1.0, 30.0, size=(n_runs, n_vehicles))
    gap[:, 0] = np.inf
    rel = rng.normal(size=(n_runs, n_vehicles))
    rel[:, 0] = 0.0
    return Sensors(own=own, gap=gap, rel_speed=rel, time=1.0)


def _copy_sensors(s: Sensors) -> Sensors:
    return Sensors(s.own.copy(), s.gap.copy(), s.rel_speed.copy(), s.time)


def _same_sensors(a: Sensors, b: Sensors) -> bool:
    return all(np.array_equal(x, y) for x, y in ((a.own, b.own), (a.gap, b.gap), (a.rel_speed, b.rel_speed)))


def _copy(view: LinkView) -> LinkView:
    return LinkView(view.sender.copy(), view.own.copy(), np.array(view.age, copy=True))


def _same(a: LinkView, b: LinkView) -> bool:
    return all(np.array_equal(x, y) for x, y in ((a.sender, b.sender), (a.own, b.own), (a.age, b.age)))


def _state_arrays(state) -> list[np.ndarray]:
    if state is None:
        return []
    return [v for v in vars(state).values() if isinstance(v, np.ndarray)]


def check_controller(controller, links: Links, n_runs: int = 3, seed: int = 0) -> None:
    """Raise AssertionError describing the first broken rule."""
    rng = np.random.default_rng(seed)
    name = getattr(controller, "name", type(controller).__name__)
    state = controller.init(n_runs)
    for _ in range(3):
        view = random_view(links, n_runs, rng)
        sensors = random_sensors(links.n, n_runs, rng)
        before, sensors_before = _copy(view), _copy_sensors(sensors)
        state_before = [a.copy() for a in _state_arrays(state)]
        u, new_state = controller.step(view, sensors, state)
        assert isinstance(u, np.ndarray) and u.shape == (n_runs, links.n), \
            f"{name}: u has shape {getattr(u, 'shape', None)}, expected {(n_runs, links.n)}"
        assert np.all(np.isfinite(u)), f"{name}: u is not finite"
        assert _same(view, before), f"{name}: step mutated the link view"
        assert _same_sensors(sensors, sensors_before), f"{name}: step mutated the sensors"
        # equal_nan: a state may use nan for "none" (the DMPC's plans, costs, modes)
        assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(_state_arrays(state), state_before)), \
            f"{name}: step mutated its input state"
        u_again, _ = controller.step(_copy(before), _copy_sensors(sensors_before), state)
        assert np.array_equal(u, u_again), f"{name}: step is not deterministic"
        assert [a.shape for a in _state_arrays(new_state)] == [a.shape for a in _state_arrays(state)], \
            f"{name}: the state changed shape"
        state = new_state
    if getattr(controller, "linear", False):
        _check_linearity(controller, links, n_runs, rng, name)


def _check_linearity(controller, links, n_runs, rng, name) -> None:
    """Affine in its inputs: u(a x + b y) = a u(x) + b u(y) whenever a + b = 1 (spacing
    offsets and other constants are allowed)."""
    state = controller.init(n_runs)
    x, y = random_view(links, n_runs, rng), random_view(links, n_runs, rng)
    sx, sy = random_sensors(links.n, n_runs, rng), random_sensors(links.n, n_runs, rng)
    a, b = 1.7, -0.7
    mix = LinkView(a * x.sender + b * y.sender, a * x.own + b * y.own, x.age)
    finite = lambda g: np.where(np.isinf(g), 0.0, g)  # noqa: E731 - the leader's gap is inf
    smix = Sensors(a * sx.own + b * sy.own, a * finite(sx.gap) + b * finite(sy.gap),
                   a * sx.rel_speed + b * sy.rel_speed, 1.0)
    smix.gap[:, 0] = np.inf
    ux, _ = controller.step(x, sx, state)
    uy, _ = controller.step(LinkView(y.sender, y.own, x.age), sy, state)
    um, _ = controller.step(mix, smix, state)
    assert np.allclose(um, a * ux + b * uy, rtol=1e-9, atol=1e-9), f"{name}: declared linear (affine) but is not"
