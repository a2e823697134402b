"""Sums and minima over pairs of entities, in the layout XLA:CPU fuses best.

A pair sum ``sum_o f(i, o)`` (over obstacles ``o`` in eq. 11, over neighbours ``j`` in eq. 21)
is written as a fold over the *other* entity: each term is an element-wise function of
``(n, *B)`` robot arrays and the ``o``-th slice of the other entity's arrays. Unrolled, a block
of terms becomes one fused loop over ``(n, *B)`` that never writes an ``(n, m, *B)`` pair array
to memory; XLA:CPU's reductions over a short pair axis instead materialise every intermediate
pair array and re-read it (``docs/architecture.md`` has the measurements).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
from jax import lax

#: Entities unrolled per fused block in :func:`fold`; more than this many are scanned over in
#: blocks (bounds the size of one fused loop, hence compile time, for large swarms and maps).
BLOCK = 16


def fold(term: Callable[..., jax.Array], others: tuple[jax.Array, ...],
         combine: Callable = jnp.add) -> jax.Array:
    """``sum_o term(*(a[o] for a in others))`` over the leading axis ``o`` of ``others``
    (or another associative ``combine``, e.g. ``jnp.minimum``).

    ``others`` are ``(m, ...)`` arrays describing one entity per index ``o`` (positions, masks);
    ``term`` returns the contribution of entity ``o`` to every robot, ``(n, *B)``; it must be
    element-wise in the rows it is given (broadcasting them), which it gets as ``a[o:o + 1]``,
    the leading axis kept (the fold's result has the shape of ``term(*(a[o] ...))``). Up to
    :data:`BLOCK` entities are unrolled into one expression; beyond, a ``lax.scan`` runs over
    blocks of :data:`BLOCK` (the last one zero-padded: padded entities must have a false mask
    among ``others``, so that ``term`` gives the identity of ``combine`` for them).
    """
    m = others[0].shape[0]
    # each entity's rows are sliced with their leading axis kept, (1, ...), and the block's
    # total takes the shape a term has on a[o] once, at its end: XLA's reshape mover would
    # otherwise sink the reshape of every a[o] through the whole chain of terms, one
    # operation per round of its simplification passes (18 rounds in the paper's program, the
    # cap of 25 at 16 robots among 24 obstacles). The same numbers: the terms are element-wise
    # (measured: the same bits in every program compared, in as many kernels or fewer)
    one = jax.eval_shape(term, *(a[0] for a in others))

    def block_sum(blk, count):
        total = term(*(_row(a, 0) for a in blk))
        for o in range(1, count):
            total = combine(total, term(*(_row(a, o) for a in blk)))
        return jax.tree_util.tree_map(lambda t, s: t.reshape(s.shape), total, one)

    if m <= BLOCK:
        return block_sum(others, m)
    n_blocks = -(-m // BLOCK)
    pad = n_blocks * BLOCK - m
    blocks = tuple(jnp.pad(a, [(0, pad)] + [(0, 0)] * (a.ndim - 1))
                   .reshape((n_blocks, BLOCK) + a.shape[1:]) for a in others)
    first = block_sum(tuple(b[0] for b in blocks), BLOCK)
    rest = tuple(b[1:] for b in blocks)
    total, _ = lax.scan(lambda acc, blk: (combine(acc, block_sum(blk, BLOCK)), None), first,
                        rest)
    return total


def _row(a, o: int):
    """Entity ``o`` of ``a``, its leading axis kept, ``(1, ...)``: a slice of a JAX array, of
    a NumPy one on the host (a host constant, such as the robots' indices, stays one, and
    what is computed from it is decided while tracing)."""
    return a[o:o + 1]


def fold_pairs(term: Callable[..., jax.Array], robots: tuple[jax.Array, ...],
               others: tuple[jax.Array, ...], combine: Callable = jnp.add) -> jax.Array:
    """``combine`` over every robot ``i`` and other entity ``o`` of
    ``term(*(a[i] for a in robots), *(b[o] for b in others))``: ``(*B)``.

    Both loops are folds (:func:`fold`), robots outside, so each term is an element-wise function of
    ``(*B)`` rows of the inputs and the whole double sum is one fused loop over the batch that
    reads the inputs and writes only its result (a reduction over the robot axis of a fused
    ``(n, *B)`` expression instead slices that expression row by row, which XLA:CPU does not
    vectorise). The order is fixed: robot by robot, entity by entity.
    """
    return fold(lambda *ri: fold(lambda *oo: term(*ri, *oo), others, combine), robots, combine)


def ordered(z: jax.Array, combine: Callable = jnp.add, n_axes: int = 1) -> jax.Array:
    """Reduce the leading ``n_axes`` axes of ``z`` with ``combine`` in index order:
    ``(*lead, *B) -> (*B)``; ``ordered(z)`` is the sum, ``ordered(z, jnp.minimum)`` the minimum.

    A sequential fold (:func:`fold`) of element-wise operations, so every variant's result is
    rounded the same way whatever the batch ``B`` around it. XLA's own reductions and dots
    choose their order and their kernels by the shape they are compiled for (tiled dot kernels,
    vectorised reduction loops, library kernels above a size), which made a variant's bits
    depend on the size of its batch.

    :func:`fold` pads its last block with zeros, the identity of a sum only (a minimum over
    19 values took the zeros of 13 padded ones); so the entries beyond the last whole block
    are folded apart and combined after, which is the padded fold's order exactly.
    """
    lead = z.shape[:n_axes]
    flat = z.reshape((math.prod(lead),) + z.shape[n_axes:])
    whole = flat.shape[0] // BLOCK * BLOCK
    if whole in (0, flat.shape[0]):
        return fold(lambda zi: zi, (flat,), combine)
    return combine(fold(lambda zi: zi, (flat[:whole],), combine),
                   fold(lambda zi: zi, (flat[whole:],), combine))


def over_robots(combine: Callable, init, *zs: jax.Array):
    """Fold per-robot arrays over the robot axis, in robot order: ``combine(acc, *z_i)`` for
    ``i = 0 .. n-1``, starting from ``init``; each ``z`` is ``(n, *B)``, ``acc`` a pytree of
    ``(*B)`` arrays.

    A ``lax.scan`` over the robots. Its operands are loop inputs, which XLA must write to memory
    first, so a per-robot field is computed once, in one fused loop, and the fold reads it.
    XLA:CPU's own reductions instead either fuse into every consumer, re-deriving the field for
    every robot (8x slower on the core case), or run as library kernels above a batch size;
    the contraction with ones used before kept a kernel boundary but rounded in an order the
    dot kernel chose for the batch size at hand. Here the order is fixed, so every variant's
    result is bitwise the same whatever the batch around it.
    """
    return lax.scan(lambda acc, z: (combine(acc, *z), None), init, zs)[0]


def robot_sum(z: jax.Array) -> jax.Array:
    """``sum_i z_i`` over the robot axis, ``(n, *B) -> (*B)``: ``((0 + z_0) + z_1) + ...``."""
    return over_robots(jnp.add, jnp.zeros_like(z[0]), z)
