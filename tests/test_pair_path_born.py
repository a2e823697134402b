"""The pair path's pieces made once: the control law's dense pair sources
(``controller.every_obstacle``, ``controller.every_robot``), ``init`` and ``step`` born
together (``swarm.make_swarm``), and the config schemas whose defaults come from the
dataclasses that define them. Tiny scenes, few steps."""

import dataclasses

import jax
import numpy as np
from test_sharing import HOOD, MEAN, OWN, _scene

from swarm_jax import controller as C
from swarm_jax import fields as F


def test_the_dense_sources_given_explicitly_are_the_default_bit_for_bit():
    # None (what the dense path passes) and every_obstacle / every_robot are one source
    k, w, p = _scene()
    g = p.gains
    readings = (("own", OWN), ("mean", MEAN), ("hood", HOOD),
                ("sum", dataclasses.replace(MEAN, obstacle_sum="sum")))

    def run(k, w):
        out = {}
        _, field_t = C.target_term(k, w, g)
        for name, model in readings:
            every_o, every_r = C.every_obstacle(w), C.every_robot(k, w)
            out[name] = (C.control_input(k, w, g, model),
                         C.control_input(k, w, g, model, every_o, every_r))
            out[name + "/obstacle"] = (C.obstacle_term(k, w, g, field_t, model),
                                       C.obstacle_term(k, w, g, field_t, model, every_o,
                                                       every_r))
        kd = F.link_kd(g, MEAN)
        out["link"] = (C.link_term(k, w, g, kd), C.link_term(k, w, g, kd, C.every_robot(k, w)))
        return out

    out = jax.jit(run)(k, w)
    for name, (default, explicit) in out.items():
        default, explicit = np.asarray(default), np.asarray(explicit)
        assert np.abs(default).max() > 0, name  # the scene exercises the term
        assert np.array_equal(default, explicit), name
    # the sources are marked dense, and the neighbour lists' are not
    assert C.every_obstacle(w).every and C.every_robot(k, w).every
    assert not C.Slots((w.ox,)).every
