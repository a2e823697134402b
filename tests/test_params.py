"""Parameters and options (``swarm_jax.params``): the pytree of floats and its dotted names,
the named limits, the presets of the readings, and the rule table behind every refusal (each
rule's message is checked in ``tests/test_refusals.py``; here what the table returns)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import params as P


def test_params_are_a_pytree_of_float_leaves_named_by_dotted_names():
    p = P.Params()
    leaves = jax.tree_util.tree_leaves(p)
    assert len(leaves) == len(P.PARAM_NAMES) and all(isinstance(x, float) for x in leaves)
    flat = P.flat_params(p)
    assert tuple(flat) == P.PARAM_NAMES and flat["gains.c1"] == p.gains.c1
    assert {n.partition(".")[0] for n in P.PARAM_NAMES} == {"gains", "sim", "metric"}


def test_replace_flat_round_trips_and_refuses_an_unknown_name():
    p = P.replace_flat(P.Params(), **{"gains.c1": 0.5, "sim.dt": 0.02})
    assert (p.gains.c1, p.sim.dt) == (0.5, 0.02) and p.gains.c2 == P.Params().gains.c2
    assert P.replace_flat(P.Params(), **P.flat_params(p)) == p
    with pytest.raises(KeyError, match="unknown parameter 'gains.nope'"):
        P.replace_flat(p, **{"gains.nope": 1.0})


def test_as_arrays_casts_every_leaf_and_keeps_batched_leaves():
    p = P.replace_flat(P.Params(), **{"gains.k_tp": np.array([1.0, 2.0, 3.0])})
    a = P.as_arrays(p, jnp.float32)
    assert all(x.dtype == jnp.float32 for x in jax.tree_util.tree_leaves(a))
    assert a.gains.k_tp.shape == (3,) and a.gains.c1.shape == ()


def test_the_limits_name_is_read_back_from_the_values():
    for name, lim in P.LIMITS.items():
        assert P.limits_name(lim.v_max, lim.u_max) == name
    assert P.limits_name(1.0, 0.25) == "custom"
    assert P.limits_name(2.0, 0.25, "smooth") == "paper+smooth"
    assert (P.SimParams().v_max, P.SimParams().u_max) == (P.LIMITS["paper"].v_max,
                                                          P.LIMITS["paper"].u_max)


def test_the_presets_are_readings_that_differ_where_documented():
    assert P.DEFAULT_MODEL is P.PAPER_CALIBRATED
    assert P.PAPER_LITERAL.obstacle_sum == "sum" and P.PAPER_LITERAL.link_kd == "eq25_printed"
    diff = {f.name for f in dataclasses.fields(P.ModelOptions)
            if getattr(P.PAPER_LITERAL, f.name) != getattr(P.PAPER_CALIBRATED, f.name)}
    assert {"obstacle_sum", "link_kd"} <= diff
    hash(P.PAPER_CALIBRATED), hash(P.SimOptions())  # static options: hashable


def test_the_rule_table_is_empty_for_the_defaults_and_marks_the_offending_elements():
    assert P.param_violations(P.flat_params(P.Params())) == []
    P.validate_params(P.Params())  # no exception
    flat = P.flat_params(P.Params()) | {"gains.c1": np.array([0.5, 2.5, 0.7]),
                                        "sim.dt": np.array([0.05, 0.05, -1.0])}
    found = dict(P.param_violations(flat))
    c1 = "gains.c1 must be < gains.c2 (eq. 20)"
    assert set(found) == {c1, "sim.dt must be > 0"}
    np.testing.assert_array_equal(found[c1], [False, True, False])
    np.testing.assert_array_equal(found["sim.dt must be > 0"], [False, False, True])
    # the rules of the run's dtype: fine in float64, an overflow in float32
    big = P.flat_params(P.Params()) | {"gains.k_op": 1e300}
    assert P.param_violations(big, "float64") == []
    assert [m for m, _ in P.param_violations(big, "float32")][0].startswith(
        "gains.k_op overflows float32")
