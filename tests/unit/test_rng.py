"""Random streams: a run's draws do not depend on how many are taken at once."""

import numpy as np
import pytest

from platoonlab.core.rng import RandomStream, run_keys


@pytest.mark.parametrize("distribution", ["uniform", "normal"])
def test_draws_taken_many_at_a_time_equal_draws_taken_one_by_one(distribution):
    keys = run_keys(4, 3)
    one_by_one = RandomStream(keys, "test", 2, chunk=7, distribution=distribution)
    expected = np.array([one_by_one.draw().copy() for _ in range(40)])
    batched = RandomStream(keys, "test", 2, chunk=7, distribution=distribution)
    # Requests that straddle chunk refills, kept while later ones are drawn.
    parts = [batched.draw_many(n) for n in (3, 9, 1, 15, 12)]
    np.testing.assert_array_equal(np.concatenate(parts), expected)
