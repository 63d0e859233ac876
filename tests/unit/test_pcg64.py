"""The compiled uniform draws are numpy's: PCG64 seeded by SeedSequence, Generator.random."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from platoonlab.core import rng
from platoonlab.core import pcg64
from platoonlab.core.pcg64 import fill_uniforms, pcg64_states

seeds = st.integers(0, 2**96)
spawn_keys = st.lists(st.integers(0, 2**40), min_size=0, max_size=3).map(tuple)


def numpy_generator(seed, key):
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=key)))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(seeds, spawn_keys), min_size=1, max_size=6), st.integers(1, 40), st.integers(1, 3))
def test_states_and_draws_equal_numpy(streams, count, width):
    states = pcg64_states([s for s, _ in streams], [key for _, key in streams])
    for k, (seed, key) in enumerate(streams):
        expected = np.random.PCG64(np.random.SeedSequence(seed, spawn_key=key)).state["state"]
        assert (int(states[k, 0]) << 64 | int(states[k, 1])) == expected["state"]
        assert (int(states[k, 2]) << 64 | int(states[k, 3])) == expected["inc"]
    out = np.empty((count, len(streams), width))
    fill_uniforms(states, out)
    more = np.empty((3, len(streams), width))
    fill_uniforms(states, more)  # the streams go on where they stopped
    for k, (seed, key) in enumerate(streams):
        gen = numpy_generator(seed, key)
        np.testing.assert_array_equal(out[:, k], gen.random((count, width)))
        np.testing.assert_array_equal(more[:, k], gen.random((3, width)))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 2**32 - 1), min_size=1, max_size=5), st.integers(0, 3), st.data())
def test_streams_of_one_word_values_are_seeded_at_once_as_numpy_seeds_them(seeds, key_length, data):
    """A batch's streams (uint32 seeds, keys of one length) take the array path."""
    word = st.integers(0, 2**32 - 1)
    keys = [tuple(data.draw(st.lists(word, min_size=key_length, max_size=key_length))) for _ in seeds]
    assert pcg64._one_word_entropy(seeds, keys) is not None
    states = pcg64_states(seeds, keys)
    for k, (seed, key) in enumerate(zip(seeds, keys)):
        expected = np.random.PCG64(np.random.SeedSequence(seed, spawn_key=key)).state["state"]
        assert (int(states[k, 0]) << 64 | int(states[k, 1])) == expected["state"]
        assert (int(states[k, 2]) << 64 | int(states[k, 3])) == expected["inc"]


def test_random_stream_draws_the_same_with_or_without_the_compiled_generators(monkeypatch):
    keys = rng.run_keys(2024, 5)
    compiled = rng.RandomStream(keys, "beacon/phase3/latency", 2, chunk=7)
    assert compiled._states is not None
    monkeypatch.setattr(rng, "_compiled_states", lambda keys, consumer: None)
    reference = rng.RandomStream(keys, "beacon/phase3/latency", 2, chunk=7)
    assert reference._states is None
    np.testing.assert_array_equal(compiled.draw_many(30), reference.draw_many(30))
    np.testing.assert_array_equal(compiled.draw(), reference.draw())
