"""A loss model written outside platoonlab (examples/platoonlab-examples: vehicles as
obstacles) named from a scenario file: its beacons lost at the rate its equation gives, the
same numbers on both engines and whatever the batch, bad params exit 2 naming the field."""

from __future__ import annotations

import numpy as np
import pytest

import platoonlab as pl
from platoonlab.core.errors import InputError
from platoonlab.network.channel import LinkChannel
from tests.engine.agreement import assert_engines_agree, both_engines

OBSTRUCTION = 'network.loss={ type = "obstruction", params = { p0 = 0.05, q = 0.3 } }'


def _model(extra=(), target="lpf-trapezoid-bernoulli"):
    return pl.build_model(pl.load(target, [OBSTRUCTION, *extra]))


def test_each_link_delivers_at_the_rate_of_its_obstacles():
    """P(delivered) = (1 - p0) (1 - q)^m, m the vehicles between sender and receiver."""
    model = _model(["runs=8"])
    links = model.links
    channel = LinkChannel(model.network.channel, np.arange(links.size), pl.run_keys(3, 8), model.grid.dt, "test")
    delivered, _ = channel.transmit(np.arange(2000) * 0.1)  # 2000 beacons x 8 runs per link
    rate = delivered.mean(axis=(0, 1))
    between = np.abs(links.receiver - links.sender) - 1
    expected = 0.95 * 0.7 ** between
    n = delivered.shape[0] * delivered.shape[1]
    assert between.max() >= 5  # the leader's links to the tail cross several vehicles
    assert np.all(np.abs(rate - expected) <= 4 * np.sqrt(expected * (1 - expected) / n) + 1e-12)


def test_both_engines_and_any_batch_give_the_same_runs():
    model = _model(["runs=3", "simulation.duration=30"])
    keys = pl.run_keys(5, 3)
    fast, reference = both_engines(model, keys)
    assert_engines_agree(fast, reference)
    one = pl.simulate(model, keys[1:2])  # run 1 alone: its draws are its own
    assert np.array_equal(one.states[:, 0], fast.states[:, 1])
    # the obstruction loses beacons: the tail's information from the leader is older
    assert fast.age[:, :, -1].mean() > fast.age[:, :, 0].mean()


def test_named_by_entry_with_the_same_numbers():
    by_entry = ('network.loss={ type = "python", entry = "platoonlab_examples.obstruction:Obstruction", '
                'params = { p0 = 0.05, q = 0.3 } }')
    keys = pl.run_keys(2, 2)
    a = pl.simulate(_model(["runs=2", "simulation.duration=20"]), keys)
    b = pl.simulate(pl.build_model(pl.load("lpf-trapezoid-bernoulli", [by_entry, "runs=2", "simulation.duration=20"])),
                    keys)
    assert np.array_equal(a.states, b.states)


@pytest.mark.parametrize("override, field", [
    ('network.loss={ type = "obstruction", params = { q = 2.0 } }', "network.loss.params.q"),
    ('network.loss={ type = "obstruction", params = { blocking = 0.1 } }', "network.loss.params.blocking"),
    ('network.loss={ type = "no-such-loss" }', "network.loss.type"),
])
def test_bad_params_name_the_field(override, field):
    with pytest.raises(InputError) as err:
        pl.load("lpf-trapezoid-bernoulli", [override])
    assert err.value.field == field


def test_a_per_link_loss_beside_a_loss_component_is_refused():
    link = 'network.links=[{ receiver = 1, sender = 0, loss = { type = "bernoulli", p = 0.5 } }]'
    with pytest.raises(InputError) as err:
        _model([link])
    assert err.value.field == "network.links[0].loss"


def test_every_installed_loss_component_passes_the_conformance_check():
    from platoonlab.components import load_component, registry
    from platoonlab.components.conformance import check_loss_component

    found = [load_component("loss", e.target) for e in registry.entries("loss") if e.origin != "built-in"]
    assert found, "the examples package registers one"
    for cls in found:
        check_loss_component(cls)


def test_the_conformance_check_catches_a_loss_model_that_breaks_the_contract():
    from platoonlab.components import LossModel
    from platoonlab.components.conformance import check_loss_component
    from platoonlab_examples.obstruction import ObstructionParams

    class Probabilities(LossModel):  # returns probabilities, not outcomes
        name, Params = "probabilities", ObstructionParams

        def delivered(self, state, uniforms, t_gen, edges):
            return 1.0 - uniforms

    class Mutator(LossModel):  # writes into its draws
        name, Params = "mutator", ObstructionParams

        def delivered(self, state, uniforms, t_gen, edges):
            uniforms[...] = 0.0
            return uniforms < 1.0

    with pytest.raises(AssertionError, match="bool array"):
        check_loss_component(Probabilities)
    with pytest.raises(AssertionError, match="changed its uniform draws"):
        check_loss_component(Mutator)
