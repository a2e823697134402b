"""Folds over entities in index order: what they reduce, whatever the padding of their blocks."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax.pairwise import BLOCK, ordered

# across the block boundaries: below one block, one, one and a bit, several and a bit
LENGTHS = [1, 2, BLOCK - 1, BLOCK, BLOCK + 1, 2 * BLOCK - 1, 2 * BLOCK, 2 * BLOCK + 1,
           4 * BLOCK, 4 * BLOCK + 1, 70]


@pytest.mark.parametrize("m", LENGTHS)
def test_ordered_reduces_exactly_the_given_entries(m):
    """Sums, minima and maxima of ``m`` entries, positive and negative: a padded last block
    must not add its padding (a minimum over 17 positive numbers once read the zeros that
    pad its second block)."""
    rng = np.random.default_rng(m)
    z = np.stack([rng.uniform(1.0, 5.0, (m, 3)), -rng.uniform(1.0, 5.0, (m, 3))], -1)
    z = z.astype(np.float32)  # (m, 3, 2): all positive in [..., 0], all negative in [..., 1]

    def reduce(z):
        return ordered(z), ordered(z, jnp.minimum), ordered(z, jnp.maximum)

    total, lo, hi = (np.asarray(x) for x in jax.jit(reduce)(jnp.asarray(z)))
    assert np.array_equal(lo, z.min(0)) and np.array_equal(hi, z.max(0))
    np.testing.assert_allclose(total, z.astype(np.float64).sum(0), rtol=1e-5)
    # the sum in index order, block by block, as the docstring promises
    want = np.zeros_like(z[0])
    for start in range(0, m, BLOCK):
        block = z[start]
        for row in z[start + 1:start + BLOCK]:
            block = block + row
        want = block if start == 0 else want + block
    assert np.array_equal(total, want)

