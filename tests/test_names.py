"""Dotted parameter names are split in one place (swarm_jax.names), for every group alike."""

from swarm_jax import names
from swarm_jax.params import PARAM_NAMES, Params, flat_params, replace_flat


def test_every_parameter_name_splits_into_its_group_and_leaf():
    p = Params()
    for name in PARAM_NAMES:
        group, leaf = names.split(name)
        assert group in names.GROUPS and names.is_param(name)
        assert getattr(getattr(p, group), leaf) == flat_params(p)[name]
        assert (names.group(name), names.leaf(name)) == (group, leaf)
    assert set(names.GROUPS) == {"gains", "sim", "metric"}


def test_names_outside_the_parameter_groups():
    assert names.split("variant") == ("", "variant") and not names.is_param("variant")
    assert names.split("scenario.name") == ("scenario", "name")
    assert not names.is_param("scenario.name") and not names.is_param("model.rotation")
    assert names.leaf("metric.goal_radius") == "goal_radius"


def test_a_sim_axis_is_a_point_like_a_gain():
    """What the search reports read for a point (:func:`swarm_jax.cli.search._gains_of`):
    a swept ``sim.dt`` changes the point's sim, not its gains."""
    from swarm_jax.cli.search import _gains_of

    class Problem:
        base = Params()
        names = ("gains.c1", "sim.dt")

    gains = _gains_of(Problem, {"gains.c1": 0.5, "sim.dt": 0.02})
    want = {names.leaf(k): v for k, v in flat_params(replace_flat(Params(), **{
        "gains.c1": 0.5})).items() if names.group(k) == "gains"}
    assert gains == want and "dt" not in gains
