"""The neighbour path's ``neighbourhood`` reading gathers the per-robot obstacle forces slot by
slot in a loop (:func:`swarm_jax.controller.neighbourhood_mean`), so that XLA:CPU computes them
once instead of once per gathered slot. Pinned here: the same bits as the gather outside the
loop (the formulation before), on both paths (the dense path's code is unchanged; its check
guards it). The cost itself: ``python -m benchmarks.neighbourhood_cost``."""

import jax
import numpy as np
import pytest
from jax import lax
from test_sharing import HOOD, SKIN, _scene

from swarm_jax import controller as C
from swarm_jax import fields as F
from swarm_jax import neighbours as N
from swarm_jax.params import Capacities

_current = C.neighbourhood_mean


def _gathered_outside(z, k, w, g, robots=None):
    """The lists' branch as it was: ``z`` gathered outside any loop (dense: unchanged)."""
    if robots is None:
        return _current(z, k, w, g)
    dt = k.px.dtype
    j, pxj, pyj, _, _, mj = robots.others
    at = jax.numpy.maximum(j, 0)

    def member(pxj, pyj, mj, zr, zi):
        d = F.unit(k.px - pxj, k.py - pyj)[0]
        c = F.linked(d, g) & w.rmask & mj
        return lax.complex(jax.numpy.where(c, zr, 0.0), jax.numpy.where(c, zi, 0.0)), \
            c.astype(dt)

    near, count = robots.fold(member, (pxj, pyj, mj, N.take(z.real, at), N.take(z.imag, at)),
                              lambda a, b: (a[0] + b[0], a[1] + b[1]))
    total = jax.numpy.where(w.rmask, z, 0.0) + near
    count = w.rmask.astype(dt) + count
    return total / jax.numpy.maximum(count, 1.0)


def _run(k, w, p):
    n, m = k.p.shape[0], w.ox.shape[0]
    caps = Capacities(obstacle_candidates=m, obstacle_slots=m, robot_candidates=n,
                      robot_slots=n - 1)
    near = N.init(k, w, p, caps, SKIN)
    obstacles, robots = N.obstacle_slots(near, 0.0), N.robot_slots(near, k, w)
    return (C.control_input(k, w, p.gains, HOOD),
            C.control_input(k, w, p.gains, HOOD, obstacles, robots), near.overflow)


@pytest.fixture(scope="module")
def both(monkeypatch_module):
    k, w, p = _scene()
    out = {}
    for name, fn in (("loop", _current), ("outside", _gathered_outside)):
        monkeypatch_module.setattr(C, "neighbourhood_mean", fn)
        # a fresh function each time: jit's trace cache is keyed by the function
        compiled = jax.jit(lambda *a: _run(*a)).lower(k, w, p).compile()
        dense, cells, overflow = compiled(k, w, p)
        assert not np.asarray(overflow).any()
        out[name] = (np.asarray(dense), np.asarray(cells))
    monkeypatch_module.undo()
    return out


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_same_bits_as_the_gather_outside_the_loop(both):
    for path, i in (("dense", 0), ("cells", 1)):
        new, old = both["loop"][i], both["outside"][i]
        assert np.isfinite(new).all() and np.abs(new).max() > 0, path
        assert np.array_equal(new, old), path

