"""Configs compose, presets exist, and bad values are refused naming the key and the rule."""

from functools import partial

import pytest

from swarm_jax import config as C
from swarm_jax.params import (
    DEFAULT_MODEL,
    ESCAPE_UNLIMITED,
    LIMITS,
    PAPER_CALIBRATED,
    PAPER_LITERAL,
    Params,
    flat_params,
)

C.register_configs()


_compose = partial(C.compose, "sim")
_compose_sweep = partial(C.compose, "swarm_sweep")


def test_presets_match_python_constants():
    assert C.model_options(_compose().model) == DEFAULT_MODEL == PAPER_CALIBRATED
    assert C.model_options(_compose("model=paper_literal").model) == PAPER_LITERAL
    assert C.model_options(_compose("model=escape_unlimited").model) == ESCAPE_UNLIMITED
    assert C.model_options(_compose("model.rotation=false").model).rotation is False
    for name, lim in LIMITS.items():
        sim = _compose(f"limits={name}").sim
        assert (sim.v_max, sim.u_max) == (lim.v_max, lim.u_max), name


def test_the_cli_default_is_the_python_default():
    """Bare swarm-sim composes exactly ``Params()`` (calibrated gains and limits) and
    ``DEFAULT_MODEL``: ``simulate(params, scenario)`` with no model runs what the CLI runs."""
    built = C.build(_compose())
    assert {k: float(v) for k, v in flat_params(built.params).items()} == flat_params(Params())
    assert built.model == DEFAULT_MODEL
    assert C.build(_compose("limits=none")).params.sim.v_max == float("inf")


def test_a_reading_may_name_its_limits():
    cfg = _compose_sweep("sweep=default")
    study = C.study(cfg)
    assert [study.limits(r) for r in study.readings] == ["paper", "none"]
    assert dict(study.readings[1].params)["sim.v_max"] == float("inf")
    with pytest.raises(C.ConfigError, match=r"sweep.readings\[0\] \(x\).limits must be one"):
        C.study(_compose_sweep("sweep=ci_smoke", "+sweep.readings=[{name: x, limits: fast}]"))


@pytest.mark.parametrize("scenario", ["paper_u_trap", "paper_u_trap_printed", "paper_wall",
                                      "u_trap", "wall", "l_shape", "clutter", "open"])
def test_every_scenario_builds(scenario):
    built = C.build(_compose(f"scenario={scenario}", "scenario.count=2"))
    assert built.scenarios.robot_x.shape[0] == 2


def test_printed_layout_differs_from_corrected():
    a = C.build(_compose("scenario=paper_u_trap")).scenarios
    b = C.build(_compose("scenario=paper_u_trap_printed")).scenarios
    assert float(a.obstacle_y[0, 3]) == 240.0 and float(b.obstacle_y[0, 3]) == 400.0


@pytest.mark.parametrize(
    "override, message",
    [
        ("gains.c1=-1.0", "gains.c1 must be > -1"),
        ("gains.c2=0.0", "gains.c2 must be > 0"),
        ("gains.c1=2.0", "gains.c1 must be < gains.c2"),
        ("gains.k_tp=0", "gains.k_tp must be > 0"),
        ("gains.r_beta=-3", "gains.r_beta must be > 0"),
        ("gains.r_alpha=0", "gains.r_alpha must be > 0"),
        ("sim.dt=0", "sim.dt must be > 0"),
        ("sim.n_steps=0", "sim.n_steps must be a positive integer"),
        ("sim.n_steps=1005", "must be a multiple of sim.metric_every"),
        ("sim.integrator=leapfrog", "sim.integrator must be one of"),
        ("model.link_kd=guess", "model.link_kd must be one of"),
        ("model.obstacle_sum=max", "model.obstacle_sum must be one of"),
        ("scenario=u_trap scenario.n_robots=1", "scenario.n_robots must be >= 2"),
        ("scenario=u_trap scenario.mouth_width=[50,10]", "scenario.mouth_width must be a finite"),
        ("scenario.family=labyrinth", "scenario.family must be one of"),
        ("gains.k_1j=nan", "gains.k_1j must be finite"),
    ],
)
def test_bad_values_are_refused_with_the_key(override, message):
    with pytest.raises(C.ConfigError, match=message.replace("[", r"\[")):
        C.build(_compose(*override.split()))


def test_custom_scenario_rules():
    base = ("scenario.family=custom", "scenario.name=mine", "scenario.target=[100,100]",
            "scenario.obstacles=[[50,50]]")
    with pytest.raises(C.ConfigError, match="at least two robots"):
        C.build(_compose(*base, "scenario.robots=[[0,0]]"))
    with pytest.raises(C.ConfigError, match="non-finite"):
        C.build(_compose(*base, "scenario.robots=[[0,0],[inf,1]]"))
    ok = C.build(_compose(*base, "scenario.robots=[[0,0],[10,0]]"))
    assert ok.scenarios.robot_x.shape == (1, 2)


def test_unknown_preset_and_wrong_type_fail_at_composition():
    from hydra.errors import ConfigCompositionException
    from omegaconf.errors import ValidationError

    with pytest.raises(ConfigCompositionException, match="model"):
        _compose("model=not_a_preset")
    with pytest.raises((ValidationError, ConfigCompositionException)):
        _compose("gains.c1=abc")
    with pytest.raises(ConfigCompositionException):
        _compose("gains.not_a_gain=1.0")


def _default(f):
    import dataclasses

    v = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    return list(v) if isinstance(v, tuple) else v


def test_the_config_defaults_are_the_simulators_own():
    """Every key of ``sim`` and ``scenario`` that a simulator dataclass has takes its default
    from there (the large scenes' ``n_robots``, ``n_obstacles``, ``rotation`` and ``target``
    are the ones the procedural and custom families name first)."""
    import dataclasses

    from swarm_jax import maps as MP
    from swarm_jax import scenarios as S
    from swarm_jax.params import SimOptions, SimParams

    def defaults(cls):
        return {f.name: _default(f) for f in dataclasses.fields(cls)}

    sim, scn = defaults(C.SimConfig), defaults(C.ScenarioConfig)
    assert set(sim) == set(defaults(SimParams)) | set(defaults(SimOptions)) - {"capacities"} \
        | {"dtype"}
    for cls, mine, own in ((SimParams, sim, ()), (SimOptions, sim, ("capacities",)),
                           (S.ScenarioSpec, scn, ("family", "rotation")),
                           (MP.MapSpec, scn, ("family", "rotation", "n_robots", "n_obstacles",
                                              "target"))):
        for k, v in defaults(cls).items():
            if k not in own:
                assert mine[k] == v, (cls.__name__, k)
    assert (scn["n_robots"], scn["n_obstacles"], scn["rotation"]) == (4, 16, None)
    assert C.MAP_KEYS == tuple(k for k in defaults(MP.MapSpec) if k not in defaults(
        S.ScenarioSpec) and k != "target")


def test_the_map_keys_are_read_by_the_large_scenes_alone():
    from swarm_jax.cli.help import family_fields
    from swarm_jax.maps import MAP_FAMILIES
    from swarm_jax.scenarios import FAMILIES, PAPER_CASES

    others = [*PAPER_CASES, *FAMILIES, "custom"]
    for k in C.MAP_KEYS:
        assert not any(k in family_fields(f) for f in others), k
        assert any(k in family_fields(f) for f in MAP_FAMILIES), k


def test_a_late_key_enters_the_definition_only_where_it_is_read():
    plain = C.study(_compose_sweep("sweep=ci_smoke")).definition  # on the dense path
    assert {"saturation", "neighbours", "neighbour_skin"}.isdisjoint(plain["sim"])
    assert "levels" not in plain["sweep"]["space"]
    assert all("offset_of" not in a for a in plain["sweep"]["space"]["axes"])
    assert all(set(C.MAP_KEYS).isdisjoint(sc) for sc in plain["sweep"]["scenarios"])
    late = C.study(_compose_sweep("sweep=ci_smoke", "sim.saturation=smooth",
                                  "sim.neighbours=cells")).definition
    assert late["sim"]["saturation"] == "smooth" and late["sim"]["neighbours"] == "cells"
    assert late["sim"]["neighbour_skin"] == C.SimConfig().neighbour_skin
    assert {k: v for k, v in late["sim"].items() if k not in C.LATE_KEYS[0][1] + C.LATE_KEYS[
        1][1]} == plain["sim"]



def test_the_large_scene_study_runs_64_robot_scenes_on_the_lists_under_two_sharings():
    st = C.study(_compose_sweep("sweep=large_scenes"))
    assert st.sim.neighbours == "cells"  # auto: the lists at this size
    assert [r.model.obstacle_sum for r in st.readings] == ["mean", "neighbourhood"]
    assert sorted(set(st.scenarios.family)) == ["forest", "maze"]
    assert st.scenarios.batch.robot_x.shape[-1] == 64
    # "reached" must be reachable by an 8 x 8 lattice at r0 = 20 (its corners 99 from its centre)
    assert st.definition["metric"]["goal_radius"] == 120.0


def test_compose_gives_every_apps_config_as_its_command_line_would():
    # one entry point for Python: each app's schema is stored first, so any of them composes
    for name, key in (("sim", "scenario"), ("swarm_sweep", "sweep"),
                      ("swarm_calibrate", "calibration"), ("swarm_search", "search"),
                      ("search_trial", "search_trial")):
        assert key in C.compose(name), name
    cfg = C.compose("swarm_sweep", "sweep=ci_smoke", "sim.n_steps=2000")
    assert (cfg.sweep.name, cfg.sim.n_steps) == ("ci_smoke", 2000)
    with pytest.raises(Exception, match="gains.c9"):
        C.compose("sim", "gains.c9=1")
