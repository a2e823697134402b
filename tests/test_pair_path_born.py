"""The pair path's pieces made once: the control law's dense pair sources
(``controller.every_obstacle``, ``controller.every_robot``), ``init`` and ``step`` born
together (``swarm.make_swarm``), and the config schemas whose defaults come from the
dataclasses that define them. Tiny scenes, few steps."""

import dataclasses
import re

import jax
import numpy as np
import pytest
from omegaconf import OmegaConf
from test_sharing import HOOD, MEAN, OWN, _scene

import swarm_jax as sj
from swarm_jax import config as CF
from swarm_jax import controller as C
from swarm_jax import fields as F
from swarm_jax import neighbours as N
from swarm_jax.config import ConfigError
from swarm_jax.config.sweeps import _reading, space_of
from swarm_jax.params import DEFAULT_MODEL, Limits, Params, SimOptions, SimParams
from swarm_jax.space import Axis, Space


def test_the_dense_sources_given_explicitly_are_the_default_bit_for_bit():
    # None (what the dense path passes) and every_obstacle / every_robot are one source
    k, w, p = _scene()
    g = p.gains
    readings = (("own", OWN), ("mean", MEAN), ("hood", HOOD),
                ("sum", dataclasses.replace(MEAN, obstacle_sum="sum")))

    def run(k, w):
        out = {}
        for name, model in readings:
            out[name] = (C.control_input(k, w, g, model),
                         C.control_input(k, w, g, model, C.every_obstacle(w),
                                         C.every_robot(k, w)))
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


def test_init_and_step_born_together_on_the_lists_and_a_mismatched_state_refused():
    # one pair from one sim: its init carries the lists its step reads (no check can fail);
    # states made for another path or other capacities reach a step only from elsewhere
    scn, p = sj.from_points([(0, 0), (12, 0), (0, 12)], [(40, 5), (40, 15)], (120, 5)), Params()
    sim = N.resolve(SimOptions(neighbours="cells"), scn, p)
    init, step = sj.make_swarm(sim=sim)
    state = jax.jit(init)(p, scn)
    caps = sim.capacities
    assert state.near.lists.obstacle.shape[0] == caps.obstacle_slots
    assert state.near.lists.robot.shape[0] == caps.robot_slots

    def text(f):  # the module's init(scn, params, sim) is this pair's init: the same program
        return re.sub(r"module @\S+", "module", jax.jit(f).lower(p, scn).as_text(), count=1)

    assert text(init) == text(lambda p, scn: sj.init(scn, p, sim))
    run = jax.jit(lambda s: jax.lax.fori_loop(0, 5, lambda _, s: step(s, p, scn), s))
    five = run(state)
    assert int(five.i) == 5 and not np.asarray(five.near.overflow).any()
    assert np.abs(np.asarray(five.p - state.p)).max() > 0
    # a dense state, and a state sized for other capacities, are refused before any compute
    with pytest.raises(ValueError, match="state.near is None"):
        jax.eval_shape(step, jax.eval_shape(sj.init, scn), p, scn)
    bigger = dataclasses.replace(sim, capacities=dataclasses.replace(
        caps, robot_slots=caps.robot_slots + 1))
    with pytest.raises(ValueError, match=r"state.near holds .* slots but sim.capacities has"):
        jax.eval_shape(step, jax.eval_shape(sj.make_swarm(sim=bigger)[0], p, scn), p, scn)


def test_the_space_schemas_take_their_defaults_from_axis_and_space():
    # a composed axis that sets only its name and values is the Axis of those, every other
    # field the dataclass's default, and the space the Space of it
    node = OmegaConf.merge(OmegaConf.structured(CF.SpaceConfig),
                           {"axes": [{"name": "gains.c1", "values": [0.5, 1.0]}]})
    space = space_of(OmegaConf.to_container(node))
    assert space == Space(axes=(Axis(name="gains.c1", values=(0.5, 1.0)),))
    assert [f.name for f in dataclasses.fields(CF.AxisConfig)] == [
        f.name for f in dataclasses.fields(Axis)]
    assert sorted(f.name for f in dataclasses.fields(CF.SpaceConfig)) == sorted(
        f.name for f in dataclasses.fields(Space))
    with pytest.raises(Exception, match="could not be converted to Integer"):  # still typed
        OmegaConf.merge(OmegaConf.structured(CF.SpaceConfig),
                        {"axes": [{"name": "gains.c1", "num": "many"}]})


def test_a_readings_sim_keys_are_the_limits_fields():
    names = [f.name for f in dataclasses.fields(Limits)]
    assert set(names) <= {f.name for f in dataclasses.fields(SimParams)}
    base = dataclasses.asdict(DEFAULT_MODEL)
    r = {"name": "a", "overrides": {}, "gains": {}, "limits": None,
         "sim": {k: 1.5 for k in names}}
    assert _reading(0, r, base).params == tuple(sorted((f"sim.{k}", 1.5) for k in names))
    with pytest.raises(ConfigError, match=r"a reading may set \['v_max', 'u_max'\], not \['dt'\]"):
        _reading(0, {**r, "sim": {"dt": 0.1}}, base)
