"""Dotted names are built where they are split (swarm_jax.names.join), and the search's
config schemas are derived from the space's dataclasses (each field written once)."""

import dataclasses

import pytest

from swarm_jax import names
from swarm_jax.config.sweeps import _reading
from swarm_jax.params import PARAM_NAMES, Gains
from swarm_jax.search import config as SC
from swarm_jax.sensitivity import GAIN_NAMES
from swarm_jax.space import Axis, Space


def test_join_is_the_inverse_of_split():
    for name in PARAM_NAMES + ("variant", "scenario.name"):
        assert names.join(*names.split(name)) == name
    assert names.join("sim", "dt") == "sim.dt" and names.split("sim.dt") == ("sim", "dt")
    assert names.join("", "variant") == "variant"
    with pytest.raises(ValueError, match="'a.b'"):
        names.join("a.b", "c")  # would split back as ("a", "b.c")


def test_the_joined_edges_name_real_parameters():
    assert GAIN_NAMES == tuple(n for n in PARAM_NAMES if names.group(n) == "gains")
    assert len(GAIN_NAMES) == len(dataclasses.fields(Gains))
    r = {"name": "r", "overrides": {}, "gains": {"c1": 0.5}, "sim": {"v_max": 2.0},
         "limits": None}
    assert _reading(0, r, {}).params == (("gains.c1", 0.5), ("sim.v_max", 2.0))
    limited = _reading(0, {**r, "sim": {}, "limits": "none"}, {}).params
    assert {n for n, _ in limited} <= set(PARAM_NAMES)
    assert {names.group(n) for n, _ in limited} == {"gains", "sim"}


def test_search_schemas_mirror_the_space_dataclasses():
    ax = {f.name: f for f in dataclasses.fields(Axis)}
    sa = dataclasses.fields(SC.SearchAxisConfig)
    assert [f.name for f in sa] == ["name", "low", "high", "log"]
    assert all(f.name in ax for f in sa)
    log = next(f for f in sa if f.name == "log")
    assert log.default is ax["log"].default is False
    assert [f.name for f in dataclasses.fields(SC.SearchSpaceConfig)] == ["axes", "constraints"]
    assert {"axes", "constraints"} <= {f.name for f in dataclasses.fields(Space)}
    assert SC.SearchAxisConfig.__module__ == SC.SearchSpaceConfig.__module__ == SC.__name__
