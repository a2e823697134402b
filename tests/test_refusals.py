"""Every refused input: the message names the key (or the file) and the rule, and comes before
any compute; the command lines print it as one line, ``error: ...``, and exit with status 2.

The Python API (``validate_params``, ``from_points``, ``simulate``) and the functions the apps
call on a composed config (``config.build``, ``config.study``, ``config.execution``, and
``swarm_jax.cli.refusal`` for Hydra's own errors) are checked in-process, cheaply; a
representative set through the command lines themselves: the Hydra apps as processes, all
started at once, the argparse apps' ``main(argv)`` (what their console scripts exit with)
in-process meanwhile (``docs/refusals.md`` lists the refusals).
"""

import os
import re
import subprocess
import sys

import numpy as np
import pytest
from hydra import compose, initialize_config_module

import swarm_jax as sj
from swarm_jax import config as C
from swarm_jax import rollout
from swarm_jax import scenarios as S
from swarm_jax.cli import refusal
from swarm_jax.errors import SwarmJaxError
from swarm_jax.params import SimOptions, replace_flat
from swarm_jax.search.config import register_search_configs

C.register_sweep_configs()
C.register_calibrate_configs()
register_search_configs()


def _compose(app: str, *overrides):
    with initialize_config_module(C.CONFIG_MODULE, version_base="1.3"):
        return compose(config_name=app, overrides=list(overrides))


def _raises(fn, message: str):
    """``fn()`` raises a ``ValueError`` whose message starts with ``message`` (the key first)."""
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        fn()


# ------------------------------------------------------------------------------------------
# 1. parameters: validate_params, each rule of each key (spelled out here, not read from the
#    rule table, so that a rule dropped there fails here)

POSITIVE = ["gains.k_tp", "gains.k_tv", "gains.r_tau", "gains.k_op", "gains.k_od",
            "gains.r_beta", "gains.k_1j", "gains.k_2j", "gains.k_jv", "gains.r0", "gains.r1",
            "gains.r_alpha", "sim.dt", "sim.v_max", "sim.u_max", "metric.goal_radius",
            "metric.stall_speed", "metric.stall_time", "metric.overspeed_factor",
            "metric.implausible_factor", "metric.turn_angle", "metric.left_cone"]
NON_NEGATIVE = ["gains.k_ov", "metric.robot_radius", "metric.obstacle_radius",
                "metric.settle_time", "metric.limit_tolerance", "metric.direction_time"]
UNLIMITED = ["sim.v_max", "sim.u_max"]  # inf: no limit
FINITE = [k for k in sj.params.PARAM_NAMES if k not in UNLIMITED]
LENGTHS = ["gains.r_tau", "gains.r_beta", "gains.r0", "gains.r1", "gains.r_alpha",
           "metric.goal_radius", "metric.robot_radius", "metric.obstacle_radius"]

PARAM_CASES = (
    [({k: 0.0}, None, f"{k} must be > 0") for k in POSITIVE]
    + [({k: -1.0}, None, f"{k} must be > 0") for k in POSITIVE]
    + [({k: -1.0}, None, f"{k} must be >= 0") for k in NON_NEGATIVE]
    + [({k: float("nan")}, None, f"{k} must be finite") for k in FINITE]
    + [({k: float("inf")}, None, f"{k} must be finite") for k in FINITE]
    + [({k: v}, None, f"{k} must be a number (inf: no limit)")
       for k in UNLIMITED for v in (float("nan"), -float("inf"))]
    + [({"gains.c1": -1.0}, None, "gains.c1 must be > -1 (eq. 20)"),
       ({"gains.c2": 0.0}, None, "gains.c2 must be > 0 (eq. 20)"),
       ({"gains.c1": 1.8}, None, "gains.c1 must be < gains.c2 (eq. 20)"),
       ({"gains.c1": 0.5, "gains.c2": 0.4}, None, "gains.c1 must be < gains.c2"),
       ({"metric.turn_angle": 180.0}, None, "metric.turn_angle must be < 180"),
       ({"metric.left_cone": 180.0}, None, "metric.left_cone must be < 180")]
    # the run's dtype: fine in float64, not in float32
    + [({k: 1e39}, "float32", f"{k} overflows float32")
       for k in ("gains.k_tp", "gains.k_op", "gains.c2", "sim.dt", "metric.stall_time")]
    + [({k: 1e-40}, "float32", f"{k} underflows float32")
       for k in ("gains.k_ov", "gains.k_jv", "sim.dt", "metric.limit_tolerance")]
    + [({k: 1e19, **({"gains.r_alpha": 2e19} if k == "gains.r0" else {})}, "float32",
        f"{k} is a length above the largest safe magnitude in float32") for k in LENGTHS]
    # docs/readings.md, reading 8: r_alpha must exceed r0
    + [({"gains.r_alpha": 15.0}, None, "gains.r_alpha must be > gains.r0"),
       ({"gains.r_alpha": 20.0}, None, "gains.r_alpha must be > gains.r0"),  # equal: no
       ({"gains.r0": 30.0}, None, "gains.r_alpha must be > gains.r0"),
       ({"gains.r_alpha": [22.0, 19.0]}, None, "gains.r_alpha must be > gains.r0")]
    + [({"gains.c1": [0.1, float("nan")]}, None, "gains.c1 must be finite"),  # batched leaves
       ({"sim.dt": [0.05, -0.1, 0.02]}, None, "sim.dt must be > 0"),
       ({"gains.r0": [1.0, 1e300]}, "float64", "gains.r0 is a length above")]
)


def _case_id(case):
    flat, dtype, _ = case
    return ",".join(f"{k}={v}" for k, v in flat.items()) + (f"@{dtype}" if dtype else "")


@pytest.mark.parametrize("case", PARAM_CASES, ids=map(_case_id, PARAM_CASES))
def test_validate_params_names_the_key_and_the_rule(case):
    flat, dtype, message = case
    p = replace_flat(sj.Params(), **{k: np.asarray(v) for k, v in flat.items()})
    _raises(lambda: sj.validate_params(p, dtype=dtype), message)
    if dtype == "float32":  # the same value is fine in a float64 run
        sj.validate_params(p, dtype="float64")


@pytest.mark.parametrize("value", ["abc", None, True, 1 + 2j])
def test_a_parameter_that_is_no_real_number_is_named(value):
    p = replace_flat(sj.Params(), **{"gains.k_op": value})
    _raises(lambda: sj.validate_params(p), "gains.k_op must be a")


def test_params_must_be_params():
    _raises(lambda: sj.validate_params({"gains.c1": 0.7}), "params must be a swarm_jax.Params")


# ------------------------------------------------------------------------------------------
# 2. coordinates: from_points, shapes and magnitudes in the run's dtype

ROBOTS = [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0), (10.0, 10.0)]
POINT_CASES = [
    (dict(robots=[1.0, 2.0, 3.0, 4.0]), "scenario.robots must be a list of [x, y] points "
                                        "(shape (k, 2)), got shape (4,)"),
    (dict(robots=[[0, 0, 0]] * 4), "scenario.robots must be a list of [x, y] points (shape "
                                   "(k, 2)), got shape (4, 3)"),
    (dict(robots=[]), "scenario.robots needs at least two robots (N >= 2), got 0"),
    (dict(robots=[[0, 0]]), "scenario.robots needs at least two robots (N >= 2), got 1"),
    (dict(robots=[[0, 0], [1]]), "scenario.robots must be a list of [x, y] points"),
    (dict(robots="abc"), "scenario.robots must be a list of [x, y] points"),
    (dict(robots=None), "scenario.robots must be a list of [x, y] points"),
    (dict(robots=5.0), "scenario.robots must be a list of [x, y] points (shape (k, 2)), got "
                       "shape ()"),
    (dict(robots=[[0, 0], [np.nan, 1]]), "scenario.robots has non-finite coordinates"),
    (dict(robots=[[0, 0], [np.inf, 1]]), "scenario.robots has non-finite coordinates"),
    (dict(robots=[[0, 0], [1e20, 1]]), "scenario.robots has coordinates of magnitude 1e+20, "
                                       "above the largest safe magnitude in float32"),
    (dict(robots=[[0, 0], [-5e18, 1]]), "scenario.robots has coordinates of magnitude"),
    (dict(obstacles=[[1, 2, 3]]), "scenario.obstacles must be a list of [x, y] points (shape "
                                  "(k, 2)), got shape (1, 3)"),
    (dict(obstacles=[1.0, 2.0, 3.0]), "scenario.obstacles must be a list of [x, y] points"),
    (dict(obstacles=[[50, np.nan]]), "scenario.obstacles has non-finite coordinates"),
    (dict(obstacles=[[50, 1e19]]), "scenario.obstacles has coordinates of magnitude"),
    (dict(target=[1, 2, 3]), "scenario.target must be one [x, y] (shape (2,)), got shape (3,)"),
    (dict(target=5.0), "scenario.target must be one [x, y] (shape (2,)), got shape ()"),
    (dict(target=[[1, 2]]), "scenario.target must be one [x, y] (shape (2,)), got shape (1, 2)"),
    (dict(target=None), "scenario.target must be one [x, y]"),
    (dict(target=[np.nan, 0]), "scenario.target has non-finite coordinates"),
    (dict(target=[1e20, 0]), "scenario.target has coordinates of magnitude"),
    (dict(rotation=0.0), "scenario.rotation must be +1 (cw) or -1 (ccw)"),
    (dict(rotation=[1.0, -1.0]), "scenario.rotation must be one value or one per obstacle "
                                 "(shape (1,)), got shape (2,)"),
    (dict(target_velocity=[1, 2, 3]), "scenario.target_velocity must be one [x, y]"),
    (dict(target_velocity=[np.nan, 0]), "scenario.target_velocity has non-finite velocities"),
    (dict(obstacle_velocity=[1, 2, 3]), "scenario.obstacle_velocity must be one [vx, vy] or "
                                        "one per obstacle (shape (1, 2)), got shape (3,)"),
    (dict(obstacle_velocity=[[1, 2], [3, 4]]), "scenario.obstacle_velocity must be one"),
    (dict(obstacle_velocity=[np.inf, 0]), "scenario.obstacle_velocity has non-finite"),
    (dict(dtype="float16"), "dtype must be float32 or float64, got float16"),
    # booleans are no coordinates (True would read as 1)
    (dict(robots=[[True, False], [1, 2]]), "scenario.robots must be numbers, not booleans"),
    (dict(robots=np.ones((3, 2), bool)), "scenario.robots must be numbers, not booleans"),
    (dict(robots=[[0, 0], [1, np.True_]]), "scenario.robots must be numbers, not booleans"),
    (dict(obstacles=[[False, 0]]), "scenario.obstacles must be numbers, not booleans"),
    (dict(target=[True, 1]), "scenario.target must be numbers, not booleans"),
    (dict(rotation=True), "scenario.rotation must be numbers, not booleans"),
    (dict(target_velocity=[True, 0]), "scenario.target_velocity must be numbers, not booleans"),
    (dict(obstacle_velocity=[True, False]), "scenario.obstacle_velocity must be numbers, not"),
]


@pytest.mark.parametrize("bad, message", POINT_CASES, ids=[m[:40] for _, m in POINT_CASES])
def test_from_points_names_the_argument_and_its_shape(bad, message):
    kw = {"robots": ROBOTS, "obstacles": [(50.0, 50.0)], "target": (100.0, 100.0), **bad}
    _raises(lambda: sj.from_points(**kw), message)


def test_the_coordinate_bound_is_sqrt_max_over_4_in_the_runs_dtype():
    f32, f64 = S.max_coordinate(np.float32), S.max_coordinate(np.float64)
    assert f32 == pytest.approx(np.sqrt(np.finfo(np.float32).max) / 4) and 4.6e18 < f32 < 4.7e18
    assert f64 == pytest.approx(np.sqrt(np.finfo(np.float64).max) / 4)
    # at the bound, the largest squared distance (8 M^2) is finite in float32
    m = np.float32(f32)
    assert np.isfinite(np.float32(2 * m) ** 2 + np.float32(2 * m) ** 2)
    S.check_coordinates("x", [1e20], np.float64)  # fine in float64 ...
    _raises(lambda: S.check_coordinates("x", [1e20], np.float32), "x has coordinates")  # not 32


# ------------------------------------------------------------------------------------------
# 3. simulate: a bad scenario or bad params are refused before anything compiles

def _scn(**replace):
    import dataclasses

    import jax.numpy as jnp

    base = sj.from_points(ROBOTS, [(50.0, 50.0), (60.0, 50.0)], (100.0, 100.0))
    return dataclasses.replace(base, **{k: jnp.asarray(v) for k, v in replace.items()})


SIMULATE_CASES = [
    (lambda: (sj.Params(), _scn(robot_x=[0.0, np.nan, 0.0, 10.0])),
     "scenario.robot_x has non-finite coordinates"),
    (lambda: (sj.Params(), _scn(robot_y=np.array([0.0, 1e20, 0, 1], np.float32))),
     "scenario.robot_y has coordinates of magnitude"),
    (lambda: (sj.Params(), _scn(robot_y=np.zeros(3, np.float32))),
     "scenario.robot_y has shape (3,), but scenario.robot_x has shape (4,)"),
    (lambda: (sj.Params(), _scn(obstacle_mask=np.ones(3, bool))),
     "scenario.obstacle_mask has shape (3,), but scenario.obstacle_x has shape (2,)"),
    (lambda: (sj.Params(), _scn(target_x=np.zeros(2, np.float32))),
     "scenario.target_x has shape (2,), but the scenario batch has shape ()"),
    (lambda: (sj.Params(), _scn(rotation_dir=np.array([1.0, 0.0], np.float32))),
     "scenario.rotation_dir must be +1 (cw) or -1 (ccw) for every active obstacle"),
    (lambda: (sj.Params(), _scn(obstacle_vx=np.array([np.inf, 0.0], np.float32))),
     "scenario.obstacle_vx has non-finite velocities"),
    (lambda: (sj.Params(), _scn(robot_mask=np.zeros(4, bool))),
     "scenario.robot_mask has no active robot: an empty swarm is no scenario"),
    (lambda: (sj.Params(), S.stack([_scn(), _scn(robot_mask=np.zeros(4, bool))])),
     "scenario.robot_mask has no active robot at batch index [[1]]"),
    (lambda: (replace_flat(sj.Params(), **{"gains.c1": 3.0}), _scn()),
     "gains.c1 must be < gains.c2"),
    (lambda: (replace_flat(sj.Params(), **{"gains.k_op": 1e39}), _scn()),
     "gains.k_op overflows float32"),
    (lambda: (replace_flat(sj.Params(), **{"metric.goal_radius": 1e19}), _scn()),
     "metric.goal_radius is a length above"),
]


@pytest.mark.parametrize("make, message", SIMULATE_CASES, ids=[m[:40] for _, m in SIMULATE_CASES])
def test_simulate_refuses_before_compiling(make, message, monkeypatch):
    def compiled(*_):
        raise AssertionError("simulate compiled a refused input")

    monkeypatch.setattr(rollout, "_simulate_fn", compiled)
    params, scn = make()
    _raises(lambda: sj.simulate(params, scn, sim=SimOptions(n_steps=10, metric_every=10)),
            message)


# the rest of the public API: an argument of the wrong kind is named, not an AttributeError
# deep inside; concrete parameters given to step obey the rules simulate applies

def _state():
    return sj.init(_scn())


def _c(**flat):
    return replace_flat(sj.Params(), **flat)


API_CASES = [
    ("simulate(scenario='paper_wall')", lambda: sj.simulate(sj.Params(), "paper_wall"),
     "scenario must be a swarm_jax.Scenario (from_points, make_scenario, paper_u_trap, ...), "
     "got str 'paper_wall'"),
    ("simulate(scenario=dict)", lambda: sj.simulate(sj.Params(), {"robots": ROBOTS}),
     "scenario must be a swarm_jax.Scenario"),
    ("simulate(scenario=ScenarioSpec)", lambda: sj.simulate(sj.Params(), sj.ScenarioSpec()),
     "scenario must be a swarm_jax.Scenario"),
    ("simulate(model='paper_literal')", lambda: sj.simulate(sj.Params(), _scn(), "paper_literal"),
     "model must be a swarm_jax.ModelOptions, got str 'paper_literal'"),
    ("simulate(model=dict)", lambda: sj.simulate(sj.Params(), _scn(), {"obstacle_sum": "sum"}),
     "model must be a swarm_jax.ModelOptions, got dict"),
    ("simulate(sim='fast')", lambda: sj.simulate(sj.Params(), _scn(), sim="fast"),
     "sim must be a swarm_jax.SimOptions, got str 'fast'"),
    ("simulate(sim=dict)", lambda: sj.simulate(sj.Params(), _scn(), sim={"n_steps": 10}),
     "sim must be a swarm_jax.SimOptions, got dict"),
    ("simulate(params=dict)", lambda: sj.simulate({"gains.c1": 0.5}, _scn()),
     "params must be a swarm_jax.Params, got dict"),
    ("simulate(params=Gains)", lambda: sj.simulate(sj.Gains(), _scn()),
     "params must be a swarm_jax.Params, got Gains"),
    ("simulate(params=None)", lambda: sj.simulate(None, _scn()),
     "params must be a swarm_jax.Params, got NoneType"),
    ("make_rollout(model='x')", lambda: sj.make_rollout("paper_literal", SimOptions()),
     "model must be a swarm_jax.ModelOptions"),
    ("make_rollout(sim=5)", lambda: sj.make_rollout(sj.DEFAULT_MODEL, 5),
     "sim must be a swarm_jax.SimOptions, got int 5"),
    ("make_rollout(batching='rows')", lambda: sj.make_rollout(sj.DEFAULT_MODEL, SimOptions(),
                                                             batching="rows"),
     "batching must be one of 'auto', 'minor_axis', 'vmap', 'per_variant', got 'rows'"),
    ("make_step(model='x')", lambda: sj.make_step("paper_literal"),
     "model must be a swarm_jax.ModelOptions"),
    ("make_step(integrator='euler')", lambda: sj.make_step(integrator="euler"),
     "integrator must be one of ['semi_implicit_euler', 'rk4'], got 'euler'"),
    ("make_step(sim=5)", lambda: sj.make_step(sim=5), "sim must be a swarm_jax.SimOptions"),
    ("make_step(rk4, sim euler)", lambda: sj.make_step(integrator="rk4", sim=SimOptions()),
     "make_step got integrator='rk4' and sim.integrator='semi_implicit_euler'"),
    ("step(c1 > c2)", lambda: sj.step(_state(), _c(**{"gains.c1": 3.0}), _scn()),
     "gains.c1 must be < gains.c2 (eq. 20), got gains.c1=3.0, gains.c2=1.8"),
    ("step(c1 = c2)", lambda: sj.step(_state(), _c(**{"gains.c1": 1.8}), _scn()),
     "gains.c1 must be < gains.c2 (eq. 20)"),
    ("step(c2 <= 0)", lambda: sj.step(_state(), _c(**{"gains.c2": -1.0}), _scn()),
     "gains.c2 must be > 0 (eq. 20)"),
    ("step(dt = 0)", lambda: sj.step(_state(), _c(**{"sim.dt": 0.0}), _scn()),
     "sim.dt must be > 0"),
    ("step(k_op nan)", lambda: sj.step(_state(), _c(**{"gains.k_op": np.nan}), _scn()),
     "gains.k_op must be finite"),
    ("step(r_alpha < r0)", lambda: sj.step(_state(), _c(**{"gains.r_alpha": 10.0}), _scn()),
     "gains.r_alpha must be > gains.r0"),
    ("step(k_op 1e39, float32)", lambda: sj.step(_state(), _c(**{"gains.k_op": 1e39}), _scn()),
     "gains.k_op overflows float32"),
    ("step(state='x')", lambda: sj.step("state", sj.Params(), _scn()),
     "state must be a swarm_jax.State (from swarm_jax.init), got str 'state'"),
    ("step(state=tuple)", lambda: sj.step(tuple(_state()), sj.Params(), _scn()),
     "state must be a swarm_jax.State"),
    ("step(params='x')", lambda: sj.step(_state(), "params", _scn()),
     "params must be a swarm_jax.Params, got str 'params'"),
    ("step(scenario='x')", lambda: sj.step(_state(), sj.Params(), "paper_wall"),
     "scenario must be a swarm_jax.Scenario, got str 'paper_wall'"),
    ("init(scenario='x')", lambda: sj.init("paper_wall"), "scenario must be a swarm_jax.Scenario"),
    ("init(params='x')", lambda: sj.init(_scn(), "params"), "params must be a swarm_jax.Params"),
    ("init(sim='cells')", lambda: sj.init(_scn(), sim="cells"),
     "sim must be a swarm_jax.SimOptions, got str 'cells'"),
    ("pad(scenario='x')", lambda: sj.pad("x", 4, 4), "scenario must be a swarm_jax.Scenario"),
    ("pad(down)", lambda: sj.pad(_scn(), 2, 1), "cannot pad (4 robots, 2 obstacles) down to"),
    ("stack([scn, 'x'])", lambda: sj.stack([_scn(), "x"]),
     "scenarios[1] must be a swarm_jax.Scenario, got str 'x'"),
    ("stack(scn)", lambda: sj.stack(_scn()), "scenarios must be a non-empty list of swarm_jax."
                                            "Scenario, got Scenario"),
    ("stack([])", lambda: sj.stack([]), "scenarios must be a non-empty list"),
    ("stack('ab')", lambda: sj.stack("ab"), "scenarios must be a non-empty list"),
    ("take(scenario='x')", lambda: sj.take("x", 0), "scenario must be a swarm_jax.Scenario"),
    ("make_batch(spec='u_trap')", lambda: sj.make_batch("u_trap", 0, 2),
     "spec must be a swarm_jax.ScenarioSpec, got str 'u_trap'"),
    ("make_batch(seed=-1)", lambda: sj.make_batch(sj.ScenarioSpec(), -1, 2),
     "seed must be in [0, 2^63), got -1"),
    ("make_batch(seed=2^63)", lambda: sj.make_batch(sj.ScenarioSpec(), 2 ** 63, 2),
     "seed must be in [0, 2^63)"),
    ("make_batch(seed=0.5)", lambda: sj.make_batch(sj.ScenarioSpec(), 0.5, 2),
     "seed must be an integer seed, got 0.5"),
    ("make_batch(count=2.5)", lambda: sj.make_batch(sj.ScenarioSpec(), 0, 2.5),
     "count must be an integer, got 2.5"),
    ("make_batch(count=0)", lambda: sj.make_batch(sj.ScenarioSpec(), 0, 0),
     "scenario.count must be >= 1, got 0"),
    ("ScenarioSpec(family='maze')", lambda: sj.ScenarioSpec(family="maze"),
     "scenario.family must be one of"),
    ("ModelOptions(obstacle_sum='max')", lambda: sj.ModelOptions(obstacle_sum="max"),
     "model.obstacle_sum must be one of ['sum', 'mean', 'own', 'neighbourhood'], got 'max'"),
    ("ModelOptions(rotation_gain_force='all')", lambda: sj.ModelOptions(
        rotation_gain_force="all"), "model.rotation_gain_force must be one of"),
    ("ModelOptions(link_kd='guess')", lambda: sj.ModelOptions(link_kd="guess"),
     "model.link_kd must be one of"),
    ("ModelOptions(obstacle_damping_sign=0)", lambda: sj.ModelOptions(obstacle_damping_sign=0),
     "model.obstacle_damping_sign must be +1 or -1, got 0"),
    ("SimOptions(n_steps=0)", lambda: SimOptions(n_steps=0),
     "sim.n_steps must be a positive integer, got 0"),
    ("SimOptions(n_steps=True)", lambda: SimOptions(n_steps=True),
     "sim.n_steps must be a positive integer, got True"),
    ("SimOptions(n_steps=1.5)", lambda: SimOptions(n_steps=1.5),
     "sim.n_steps must be a positive integer, got 1.5"),
    ("SimOptions(metric_every=-1)", lambda: SimOptions(metric_every=-1),
     "sim.metric_every must be a positive integer"),
    ("SimOptions(n_steps=2**31)", lambda: SimOptions(n_steps=2**31),
     "sim.n_steps must be below 2**31 (the horizon is an int32 in the program), "
     "got 2147483648"),
    ("SimOptions(n_steps=105)", lambda: SimOptions(n_steps=105),
     "sim.n_steps (105) must be a multiple of sim.metric_every (10)"),
    ("SimOptions(record_every=-10)", lambda: SimOptions(record_every=-10),
     "sim.record_every must be >= 0"),
    ("SimOptions(record_every=15)", lambda: SimOptions(record_every=15),
     "sim.record_every (15) must be a multiple of sim.metric_every (10)"),
    ("SimOptions(record_every > n_steps)", lambda: SimOptions(n_steps=100, record_every=200),
     "sim.record_every (200) must be <= sim.n_steps (100)"),
    ("SimOptions(integrator='x')", lambda: SimOptions(integrator="leapfrog"),
     "sim.integrator must be one of"),
    ("SimOptions(neighbours='kd')", lambda: SimOptions(neighbours="kdtree"),
     "sim.neighbours must be one of ['dense', 'cells', 'auto'], got 'kdtree'"),
    ("SimOptions(saturation='soft')", lambda: SimOptions(saturation="soft"),
     "sim.saturation must be one of ['hard', 'smooth'], got 'soft'"),
    ("SimOptions(neighbour_skin=0)", lambda: SimOptions(neighbour_skin=0.0),
     "sim.neighbour_skin must be a finite number > 0, got 0.0"),
    ("SimOptions(neighbour_skin=nan)", lambda: SimOptions(neighbour_skin=float("nan")),
     "sim.neighbour_skin must be a finite number > 0"),
    ("SimOptions(neighbour_skin=True)", lambda: SimOptions(neighbour_skin=True),
     "sim.neighbour_skin must be a finite number > 0, got True"),
    ("SimOptions(capacities='x')", lambda: SimOptions(capacities="big"),
     "sim.capacities must be a Capacities or None"),
    ("Capacities(0, ...)", lambda: sj.params.Capacities(0, 8, 8, 8),
     "sim.capacities.obstacle_candidates must be a positive integer, got 0"),
    ("Capacities(..., 2.5)", lambda: sj.params.Capacities(8, 8, 8, 2.5),
     "sim.capacities.robot_slots must be a positive integer, got 2.5"),
]


@pytest.mark.parametrize("name", [n for n, _, _ in API_CASES])
def test_the_python_api_names_the_argument(name):
    _, call, message = next(c for c in API_CASES if c[0] == name)
    with pytest.raises(SwarmJaxError, match="^" + re.escape(message)):
        call()


def test_step_takes_good_concrete_and_traced_params():
    import jax

    st, scn = _state(), _scn()
    a = sj.step(st, sj.Params(), scn)
    b = jax.jit(sj.step)(st, sj.Params(), scn)  # traced: validation is the caller's
    assert int(a.i) == int(b.i) == 1 and np.array_equal(np.asarray(a.p), np.asarray(b.p))


# ------------------------------------------------------------------------------------------
# 4. zero obstacles: open space, one masked slot

def test_no_obstacle_is_open_space_with_one_masked_slot():
    scn = sj.from_points(ROBOTS, [], (60.0, 5.0))
    assert scn.obstacle_x.shape == (1,) and not bool(scn.obstacle_mask[0])
    assert sj.from_points(ROBOTS, np.zeros((0, 2)), (60.0, 5.0)).n_obstacles == 1
    cfg = _compose("sim", "scenario.family=custom", "scenario.name=open_space",
                   "scenario.robots=[[0,0],[10,0]]", "scenario.obstacles=[]",
                   "scenario.target=[60,5]", "scenario.count=2")
    built = C.build(cfg)
    assert built.scenarios.obstacle_mask.shape == (2, 1)
    assert not np.asarray(built.scenarios.obstacle_mask).any()


def test_in_open_space_the_swarm_reaches_the_target_in_a_straight_line():
    sim = SimOptions(n_steps=400, metric_every=10, record_every=10)
    p = replace_flat(sj.Params(), **{"sim.dt": 0.1})  # 40 s: time to arrive
    target = (60.0, 5.0)  # on the line y = 5 through the robots' centroid (5, 5)
    m, traj = sj.simulate(p, sj.from_points(ROBOTS, [], target), sim=sim)
    assert float(m.reached) == 1.0 and float(m.success) == 1.0
    assert float(m.min_obstacle_clearance) == np.inf  # nothing to clear
    assert float(m.swept_angle) == 0.0 and np.isnan(float(m.first_turn_time))
    cy = np.asarray(traj.py).mean(-1)
    assert np.abs(cy - 5.0).max() < 1e-4  # the centroid keeps to the line (float32 rounding)
    # the same bits as with an obstacle so far that no robot ever senses it
    _, far = sj.simulate(p, sj.from_points(ROBOTS, [(1e5, 1e5)], target), sim=sim)
    assert np.array_equal(traj.px, far.px) and np.array_equal(traj.py, far.py)


# ------------------------------------------------------------------------------------------
# 5. composed app configs: what the apps call (config.build, config.study, config.execution)

BUILD_CASES = [
    ("gains.c1=3.0", "gains.c1 must be < gains.c2"),
    ("gains.k_op=1e39", "gains.k_op overflows float32"),
    ("gains.k_ov=1e-40", "gains.k_ov underflows float32"),
    ("gains.r_beta=1e19", "gains.r_beta is a length above"),
    ("sim.v_max=-1", "sim.v_max must be > 0"),
    ("sim.v_max=-inf", "sim.v_max must be a number (inf: no limit)"),
    ("sim.u_max=nan", "sim.u_max must be a number (inf: no limit)"),
    ("sim.record_every=-10", "sim.record_every must be >= 0"),
    ("sim.record_every=15", "sim.record_every (15) must be a multiple of sim.metric_every"),
    ("sim.metric_every=0", "sim.metric_every must be a positive integer"),
    ("gains.r_alpha=15", "gains.r_alpha must be > gains.r0 (a link must reach beyond its rest "
                         "length), got gains.r0=20.0, gains.r_alpha=15.0"),
    ("gains.r0=25", "gains.r_alpha must be > gains.r0"),
    ("sim.record_every=20 sim.n_steps=10", "sim.record_every (20) must be <= sim.n_steps (10)"),
    ("sim.record_every=12010", "sim.record_every (12010) must be <= sim.n_steps (12000)"),
    ("scenario.seed=-1", "scenario.seed must be in [0, 2^63), got -1"),
    ("scenario=u_trap scenario.seed=9223372036854775808", "scenario.seed must be in [0, 2^63)"),
    ("scenario=forest scenario.seed=-7", "scenario.seed must be in [0, 2^63), got -7"),
    ("sim.dtype=float16", "sim.dtype must be float32 or float64, got 'float16'"),
    ("model.obstacle_damping_sign=2", "model.obstacle_damping_sign must be +1 or -1"),
    ("model.rotation_gain_norm=max", "model.rotation_gain_norm must be one of"),
    ("model.link_kd_sign=up", "model.link_kd_sign must be one of"),
    ("scenario.count=0", "scenario.count must be >= 1"),
    ("scenario.rotation=up", "scenario.rotation must be cw, ccw or random"),
    ("scenario.rotation=random", "scenario.rotation=random applies to procedural families"),
    ("scenario.start_jitter=-1", "scenario.start_jitter must be a finite number >= 0"),
    ("scenario.target_velocity=[1,2,3]", "scenario.target_velocity must be one [vx, vy]"),
    ("scenario.target_velocity=[nan,0]", "scenario 'paper_u_trap': scenario.target_vx has "
                                         "non-finite velocities"),
    ("snapshots=-1", "snapshots must be >= 0"),
    ("progress=maybe", "progress must be auto, true or false, got 'maybe'"),
    ("progress=1", "progress must be auto, true or false, got 1"),
    ("scenario=u_trap scenario.center=[1e20,0]", "scenario.center has coordinates of "
                                                 "magnitude 1e+20"),
    ("scenario=u_trap scenario.center=[1,2,3]", "scenario.center must be [x, y]"),
    ("scenario=u_trap scenario.n_obstacles=0", "scenario.n_obstacles must be >= 1"),
    ("scenario=u_trap scenario.cluster_size=0", "scenario.cluster_size must be > 0"),
    ("scenario=clutter scenario.clutter_box=-5", "scenario.clutter_box must be a finite"),
    ("scenario=wall scenario.position_jitter=nan", "scenario.position_jitter must be a finite"),
    ("scenario=u_trap scenario.spacing=[0,1]", "scenario.spacing must be > 0"),
    ("scenario=u_trap scenario.depth=[5,inf]", "scenario.depth must be a finite range"),
    ("scenario=u_trap scenario.rotation=sideways", "scenario.rotation must be cw, ccw or"),
    ("scenario.family=custom scenario.name=x scenario.robots=[[0,0],[1,1]] "
     "scenario.obstacles=[[1,2,3]] scenario.target=[5,5]",
     "scenario.obstacles must be a list of [x, y] points (shape (k, 2)), got shape (1, 3)"),
    ("scenario.family=custom scenario.name=x scenario.robots=[[0,0],[1e20,1]] "
     "scenario.obstacles=[] scenario.target=[5,5]", "scenario.robots has coordinates of magn"),
    ("scenario.family=custom scenario.name=x scenario.robots=abc scenario.obstacles=[] "
     "scenario.target=[5,5]", "scenario.robots must be a list of [x, y] points"),
    ("scenario.family=custom scenario.name=x scenario.robots=[[0,0],[1,1]] "
     "scenario.obstacles=[] scenario.target=[5,5,5]", "scenario.target must be one [x, y]"),
    ("scenario.family=custom scenario.name=x scenario.robots=[[0,0],[1,1]] "
     "scenario.target=[5,5]", "scenario family 'custom' needs scenario.robots"),
]


@pytest.mark.parametrize("overrides, message", BUILD_CASES, ids=[o for o, _ in BUILD_CASES])
def test_swarm_sim_config_is_refused_naming_the_key(overrides, message):
    with pytest.raises(C.ConfigError, match="^" + re.escape(message)):
        C.build(_compose("sim", *overrides.split()))


# the large-scene families: sizes refused by the estimate of what building a map takes, before
# anything is allocated (maps.check_size), non-finite sizes, and swarms that start off the map
MAP_CASES = [
    ("scenario=forest scenario.tree_spacing=0.001", "scenario family 'forest': scenario."
     "tree_spacing=0.001 in scenario.size=[1200.0, 800.0] asks for about 7.15e+04 GiB to build "
     "one map, above the limit of 4 GiB"),
    ("scenario=forest scenario.tree_spacing=0.05", "scenario family 'forest': scenario."
     "tree_spacing=0.05 in scenario.size=[1200.0, 800.0] asks for about"),
    ("scenario=forest scenario.size=[1e7,1e7] scenario.clearing=40",
     "scenario family 'forest': scenario.tree_spacing=40 in scenario.size=[10000000.0, "
     "10000000.0] asks for about"),
    ("scenario=forest scenario.n_robots=1000000", "scenario.n_robots (1000000) at scenario."
     "robot_spacing 20 start in a lattice of side 20000, which does not fit the forest"),
    ("scenario=forest scenario.n_robots=2000", "scenario.n_robots (2000) at scenario."
     "robot_spacing 20 start in a lattice of side 900"),
    ("scenario=forest scenario.robot_spacing=500", "scenario.n_robots (64) at scenario."
     "robot_spacing 500 start in a lattice of side 4000"),
    ("scenario=forest scenario.clearing=600", "scenario.n_robots (64) at scenario.robot_spacing"
     " 20 start in a lattice of side 160, which does not fit the forest"),
    ("scenario=forest scenario.size=[inf,800]", "scenario.size must be finite numbers, got "
     "[inf, 800.0]"),
    ("scenario=forest scenario.size=[1200,nan]", "scenario.size must be finite numbers"),
    ("scenario=forest scenario.size=[0,800]", "scenario.size must be > 0"),
    ("scenario=forest scenario.size=[1200]", "scenario.size must be [x, y] or [low, high]"),
    ("scenario=forest scenario.clearing=nan", "scenario.clearing must be a finite number >= 0"),
    ("scenario=forest scenario.clearing=inf", "scenario.clearing must be a finite number >= 0"),
    ("scenario=forest scenario.clearing=-1", "scenario.clearing must be a finite number >= 0"),
    ("scenario=forest scenario.tree_spacing=nan", "scenario.tree_spacing must be a finite "
                                                  "number > 0"),
    ("scenario=forest scenario.tree_spacing=0", "scenario.tree_spacing must be a finite number"),
    ("scenario=forest scenario.tree_spacing=-40", "scenario.tree_spacing must be a finite"),
    ("scenario=forest scenario.robot_spacing=0", "scenario.robot_spacing must be a finite"),
    ("scenario=forest scenario.robot_spacing=inf", "scenario.robot_spacing must be a finite"),
    ("scenario=forest scenario.n_robots=1", "scenario.n_robots must be >= 2 (N >= 2), got 1"),
    ("scenario=forest scenario.n_obstacles=-1", "scenario.n_obstacles must be >= 0, got -1"),
    ("scenario=forest scenario.n_obstacles=3", "scenario.n_obstacles (3) is smaller than the "
                                               "map's"),
    ("scenario=forest scenario.rotation=up", "scenario.rotation must be cw, ccw or random"),
    ("scenario=corridor scenario.max_turn_deg=nan", "scenario.max_turn_deg must be a finite "
                                                    "number >= 0, got nan"),
    ("scenario=corridor scenario.max_turn_deg=inf", "scenario.max_turn_deg must be a finite"),
    ("scenario=corridor scenario.max_turn_deg=-10", "scenario.max_turn_deg must be a finite"),
    ("scenario=corridor scenario.corridor_length=[300,inf]", "scenario.corridor_length must be "
                                                             "finite numbers"),
    ("scenario=corridor scenario.corridor_length=[500,300]", "scenario.corridor_length must be "
                                                             "0 < low <= high"),
    ("scenario=corridor scenario.corridor_length=[0,300]", "scenario.corridor_length must be"),
    ("scenario=corridor scenario.corridor_turns=-1", "scenario.size must be > 0, scenario."
                                                     "maze_cells >= 1 and scenario.corridor_turns"),
    ("scenario=corridor scenario.corridor_turns=100000000", "scenario family 'corridor': "
     "scenario.corridor_turns=100000000 legs up to 500 at scenario.point_spacing=6 asks for"),
    ("scenario=corridor scenario.point_spacing=1e-6", "scenario family 'corridor': scenario."
                                                      "corridor_turns=4 legs up to 500 at"),
    ("scenario=corridor scenario.corridor_width=nan", "scenario.corridor_width must be a finite"),
    ("scenario=corridor scenario.corridor_width=30", "scenario.corridor_width (30) cannot hold "
                                                     "the start lattice"),
    ("scenario=maze scenario.maze_cells=[100000,100000]", "scenario family 'maze': scenario."
     "maze_cells=[100000, 100000] of scenario.maze_cell=200 at scenario.point_spacing=6 asks"),
    ("scenario=maze scenario.point_spacing=1e-7", "scenario family 'maze': scenario.maze_cells="
                                                  "[6, 6] of scenario.maze_cell=200"),
    ("scenario=maze scenario.maze_cells=[0,3]", "scenario.size must be > 0, scenario.maze_cells"),
    ("scenario=maze scenario.maze_cell=inf", "scenario.maze_cell must be a finite number > 0"),
    ("scenario=maze scenario.maze_cell=50", "scenario.maze_cell (50) cannot hold the start"),
    ("scenario=maze scenario.point_spacing=0", "scenario.point_spacing must be a finite number"),
    ("scenario=occupancy", "scenario family 'occupancy' needs scenario.image, scenario.start"),
    ("scenario=occupancy scenario.image=nosuch.png scenario.start=[0,0] scenario.target=[1,1]",
     "scenario.image: no such file nosuch.png"),
    ("scenario=occupancy scenario.image=x.png scenario.start=[0,nan] scenario.target=[1,1]",
     "scenario.start must be finite numbers"),
    ("scenario=occupancy scenario.image=x.png scenario.start=[0,0] scenario.target=[inf,1]",
     "scenario.target must be finite numbers"),
    ("scenario=occupancy scenario.image=x.png scenario.start=[0,0] scenario.target=[1,1] "
     "scenario.resolution=0", "scenario.resolution must be a finite number > 0"),
    ("scenario=occupancy scenario.image=x.png scenario.start=[0,0] scenario.target=[1,1] "
     "scenario.occupied_thresh=1.5", "scenario.occupied_thresh must be in [0, 1)"),
    ("scenario=occupancy scenario.image=x.png scenario.start=[0,0] scenario.target=[1,1] "
     "scenario.origin=[0,inf]", "scenario.origin must be finite numbers"),
]


@pytest.mark.parametrize("overrides, message", MAP_CASES, ids=[o for o, _ in MAP_CASES])
def test_a_map_family_is_refused_before_it_is_built(overrides, message, monkeypatch):
    from swarm_jax import maps as MP

    if "asks for about" in message or "does not fit" in message:  # refused before building
        for name in ("poisson_disc", "maze_walls", "corridor_walls", "wall_points"):
            monkeypatch.setattr(MP, name, _never_built)
    with pytest.raises(C.ConfigError, match="^" + re.escape(message)):
        C.build(_compose("sim", *overrides.split()))


def _never_built(*_, **__):
    raise AssertionError("the map was built")


def _map(tmp_path, rows=20, cols=30):
    """A map of ``rows x cols`` pixels, 2 length units each, origin (10, -5): free, a dark block
    at rows 5-8, columns 10-15 (x in [30, 42], y in [17, 25])."""
    from PIL import Image

    img = np.full((rows, cols), 254, np.uint8)
    img[5:9, 10:16] = 0
    Image.fromarray(img).save(tmp_path / "floor.png")
    (tmp_path / "floor.yaml").write_text("image: floor.png\nresolution: 2.0\n"
                                         "origin: [10.0, -5.0, 0.0]\nnegate: 0\n")
    return tmp_path / "floor.yaml"


OCCUPANCY_CASES = [
    (dict(target=(36.0, 20.0)), "scenario.target [36.0, 20.0] lies inside an obstacle of the map"),
    (dict(target=(100.0, 20.0)), "scenario.target [100.0, 20.0] lies outside the map"),
    (dict(target=(60.0, -6.0)), "scenario.target [60.0, -6.0] lies outside the map"),
    (dict(start=(25.0, 0.0)), "scenario.start [25.0, 0.0]: 2 of the 4 robots of the start "
                              "lattice lie outside the map"),
    (dict(start=(500.0, 500.0)), "scenario.start [500.0, 500.0]: 4 of the 4 robots"),
    (dict(start=(36.0, 21.0), robot_spacing=2.0), "scenario.start [36.0, 21.0]: 4 of the 4 "
                                                  "robots of the start lattice lie inside"),
    (dict(start=(30.0, 17.0), robot_spacing=4.0), "scenario.start [30.0, 17.0]: 1 of the 4 "
                                                  "robots of the start lattice lie inside"),
    (dict(n_robots=400), "scenario.start [25.0, 5.0]: "),
]


@pytest.mark.parametrize("bad, message", OCCUPANCY_CASES, ids=[m[:45] for _, m in OCCUPANCY_CASES])
def test_an_occupancy_swarm_off_the_map_or_a_target_in_a_wall_is_refused(tmp_path, bad,
                                                                          message):
    from swarm_jax import maps as MP

    kw = dict(family="occupancy", n_robots=4, image=str(_map(tmp_path)), point_spacing=1.0,
              start=(25.0, 5.0), target=(60.0, 20.0))
    MP.make_batch(MP.MapSpec(**kw), 0, 1)  # the good map builds
    _raises(lambda: MP.make_batch(MP.MapSpec(**{**kw, **bad}), 0, 1), message)


def _png_header(width: int, height: int) -> bytes:
    """A PNG's signature and header chunk only: what Pillow reads before decoding."""
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    idat = b"IDAT" + zlib.compress(b"\x00" * 64)  # the first pixels only
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk
            + struct.pack(">I", zlib.crc32(chunk)) + struct.pack(">I", len(idat) - 4) + idat
            + struct.pack(">I", zlib.crc32(idat)))


MAP_FILE_CASES = {
    # above Pillow's decompression-bomb limit (twice 89 million pixels): refused at its header
    "huge.png": (lambda d: _png_header(15000, 15000), "too large an image (Image size "
                 "(225000000 pixels) exceeds limit"),
    "big.png": (lambda d: _png_header(9000, 9000), "an image of 9000 x 9000 pixels, above "
                "the 67108864 pixels a map may have (it would take about 1.28 GiB to read)"),
    "wide.png": (lambda d: _png_header(70000, 1000), "an image of 70000 x 1000 pixels"),
    "header.png": (lambda d: _png_header(64, 64), "not a readable image"),  # truncated pixels
    "empty.png": (lambda d: b"", "not a readable image"),
    "text.pgm": (lambda d: b"P5\n30 20\n255\n" + b"\x00" * 7, "not a readable image"),
    "empty.yaml": (lambda d: b"", "an occupancy YAML must be a mapping with an 'image' entry"),
    "blank.yaml": (lambda d: b"\n\n# only a comment\n", "an occupancy YAML must be a mapping"),
    "abc.yaml": (lambda d: b"image: floor.png\nresolution: abc\n",
                 "resolution must be a finite number, got 'abc'"),
    "inf.yaml": (lambda d: b"image: floor.png\nresolution: .inf\n",
                 "resolution must be a finite number, got inf"),
    "nanorigin.yaml": (lambda d: b"image: floor.png\norigin: [0, .nan]\n",
                       "origin must be [x, y] or [x, y, yaw] of finite numbers"),
    "shortorigin.yaml": (lambda d: b"image: floor.png\norigin: [0]\n",
                         "origin must be [x, y] or [x, y, yaw]"),
    "thresh.yaml": (lambda d: b"image: floor.png\noccupied_thresh: -0.1\n",
                    "occupied_thresh must be in [0, 1), got -0.1"),
    "thresh1.yaml": (lambda d: b"image: floor.png\noccupied_thresh: 1\n",
                     "occupied_thresh must be in [0, 1), got 1"),
    "negnull.yaml": (lambda d: b"image: floor.png\nnegate: null\n",
                     "negate must be 0, 1, true or false, got None"),
    "imagenum.yaml": (lambda d: b"image: 5\n", "an occupancy YAML must be a mapping with an "
                                                "'image' entry (a file name), got {'image': 5}"),
    "imageempty.yaml": (lambda d: b"image: ''\n", "an occupancy YAML must be a mapping with"),
    "latin1.yaml": (lambda d: b"image: caf\xe9.png\n", "not a readable YAML file"),
    "tab.yaml": (lambda d: b"image: floor.png\n\tresolution: 1\n", "not a readable YAML file"),
    "scalar.yaml": (lambda d: b"floor.png\n", "an occupancy YAML must be a mapping"),
}


@pytest.mark.parametrize("name", list(MAP_FILE_CASES))
def test_a_bad_map_file_is_refused_naming_the_file(tmp_path, name, monkeypatch):
    from PIL import Image

    from swarm_jax import maps as MP

    data, message = MAP_FILE_CASES[name]
    _map(tmp_path)
    (tmp_path / name).write_bytes(data(tmp_path))
    decoded = []
    if message.startswith(("an image of", "too large")):  # by its header: never decoded
        monkeypatch.setattr(Image.Image, "load", lambda self: decoded.append(1))
    _raises(lambda: MP.read_occupancy(tmp_path / name), f"{tmp_path / name}: {message}")
    assert not decoded  # refused from the header: nothing decoded


def test_float64_takes_what_float32_refuses():
    for key in ("gains.k_op=1e39", "gains.k_ov=1e-40", "gains.r_beta=1e19"):
        with pytest.raises(C.ConfigError):
            C.params(*(_compose("sim", key)[g] for g in ("gains", "sim", "metric")))
        cfg = _compose("sim", key, "sim.dtype=float64")
        C.params(cfg.gains, cfg.sim, cfg.metric)  # no x64 switch needed to validate


STUDY_CASES = [
    ("sim.record_every=10", "sim.record_every must be 0 in a sweep"),
    ("sim.n_steps=0", "sim.n_steps must be a positive integer"),
    ("sim.dt=0", "sim.dt must be > 0"),
    ("sweep.scenarios=[]", "sweep.scenarios is empty"),
    ("sweep.space.sampler=magic", "sweep.space.sampler must be one of"),
    ("sweep.space.axes.0.name=gains.nosuch", "sweep.space.axes[0].name: unknown parameter"),
    ("sweep.space.axes.0.num=0", "sweep.space.axes[0].num must be >= 1"),
    ("sweep.space.axes.0.high=1e39", "sweep.space.axes[0] (gains.c1): gains.c1 overflows "
                                     "float32"),
    ("sweep.space.axes.1.low=1e-40", "sweep.space.axes[1] (gains.c2): gains.c2 underflows"),
    ("sweep.space.constraints=[nonsense]", "sweep.space.constraints: 'nonsense' is refused: "
                                         "unknown name 'nonsense'"),
    ("sweep.readings=[{name:a,overrides:{nosuch:1}}]",
     "sweep.readings[0] (a).overrides: unknown model keys ['nosuch']"),
    ("sweep.readings=[{name:a,gains:{nosuch:1}}]",
     "sweep.readings[0] (a).gains: unknown gains ['nosuch']"),
    ("sweep.readings=[{name:a,sim:{dt:1}}]", "sweep.readings[0] (a).sim: a reading may set"),
    ("sweep.readings=[{name:a},{name:a}]", "sweep.readings: names must be unique"),
    ("sweep.readings=[{name:a,gains:{c1:5}}]", "sweep.readings[0] (a): gains.c1 must be < "
                                               "gains.c2"),
    ("sweep.readings=[{name:a,gains:{k_op:1e39}}]", "sweep.readings[0] (a): gains.k_op "
                                                    "overflows float32"),
    ("sweep.readings=[{name:a,overrides:{link_kd:guess}}]", "model.link_kd must be one of"),
    ("+sweep.reading_grid.nosuch=[1]", "sweep.reading_grid: unknown model keys ['nosuch']"),
    ("+sweep.reading_grid.link_kd=[]", "sweep.reading_grid.link_kd must be a non-empty list"),
    ("sweep.scenarios.0.family=labyrinth", "sweep.scenarios[0] (paper_u_trap): scenario.family "
                                           "must be one of"),
    ("sweep.scenarios.1.count=0", "sweep.scenarios[1] (u_trap): scenario.count must be >= 1"),
    ("sweep.scenarios.1.n_robots=1", "sweep.scenarios[1] (u_trap): scenario.n_robots must be"),
    ("sweep.scenarios.1.name=paper_u_trap", "sweep.scenarios: names must be unique"),
    ("sweep.space.seed=-1", "sweep.space.seed must be in [0, 2^63), got -1"),
    ("sweep.space.seed=9223372036854775808", "sweep.space.seed must be in [0, 2^63)"),
    ("sweep.space.axes.0.values=[0.5,0.5]", "sweep.space.axes[0].values must be distinct for "
                                            "gains.c1, got [0.5, 0.5]"),
    ("sweep.space.axes.1.values=[1.0,2.0,1.0]", "sweep.space.axes[1].values must be distinct"),
    ("sweep.space.axes.1.name=gains.c1", "sweep.space.axes: a parameter appears twice"),
    ("sweep.space.axes.0.high=0.0", "sweep.space.axes[0]: gains.c1 range is empty"),
    ("sweep.scenarios.1.seed=-3", "sweep.scenarios[1] (u_trap): scenario.seed must be in"),
    ("gains.r_alpha=19", "gains.r_alpha must be > gains.r0"),
]


@pytest.mark.parametrize("overrides, message", STUDY_CASES, ids=[o for o, _ in STUDY_CASES])
def test_swarm_sweep_study_is_refused_naming_the_key(overrides, message):
    # the readings are read after the scenarios are built: one paper case builds fast
    paper = [] if "scenarios" in overrides else ["sweep.scenarios=[{name:p,family:paper_wall}]"]
    cfg = _compose("swarm_sweep", "sweep=ci_smoke", *paper, *overrides.split())
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        C.study(cfg)


EXECUTION_CASES = [
    ("execution.cpu_devices=-3", "execution.cpu_devices must be >= 0, got -3"),
    ("execution.chunk_size=0", "execution.chunk_size must be >= 1, got 0"),
    ("execution.chunk_size=-64", "execution.chunk_size must be >= 1, got -64"),
    ("shard.count=0", "shard.count must be >= 1, got 0"),
    ("shard.index=-1", "shard.index must be >= 0, got -1"),
    ("shard.index=2 shard.count=2", "shard.index must be < shard.count, got shard.index=2"),
    ("shard.index=5 shard.count=3", "shard.index must be < shard.count"),
]


@pytest.mark.parametrize("app", ["swarm_sweep", "swarm_calibrate"])
@pytest.mark.parametrize("overrides, message", EXECUTION_CASES,
                         ids=[o for o, _ in EXECUTION_CASES])
def test_execution_options_are_refused_naming_the_key(app, overrides, message):
    with pytest.raises(C.ConfigError, match="^" + re.escape(message)):
        C.execution(_compose(app, *overrides.split()))


CALIBRATION_CASES = [
    ("calibration.left=west", "calibration.left must be one of ['turn', 'figure']"),
    ("calibration.top=0", "calibration.top must be >= 1, got 0"),
    ("calibration.copies=0", "calibration.copies must be >= 1, got 0"),
    ("calibration.refine_readings=-2", "calibration.refine_readings must be >= 1, got -2"),
    ("calibration.refine_rounds=-1", "calibration.refine_rounds must be >= 0, got -1"),
    ("calibration.jitter=-1", "calibration.jitter must be a finite number >= 0, got -1.0"),
    ("calibration.jitter=nan", "calibration.jitter must be a finite number >= 0, got nan"),
    ("calibration.tolerance=inf", "calibration.tolerance must be a finite number >= 0"),
    ("calibration.seed=-1", "calibration.seed must be in [0, 2^63), got -1"),
    ("calibration.seed=9223372036854775808", "calibration.seed must be in [0, 2^63)"),
]


@pytest.mark.parametrize("override, message", CALIBRATION_CASES,
                         ids=[o for o, _ in CALIBRATION_CASES])
def test_calibration_options_are_refused_naming_the_key(override, message):
    from swarm_jax.cli.calibrate import check_calibration

    _raises(lambda: check_calibration(_compose("swarm_calibrate", override).calibration), message)


SEED_CASES = [(-1, "must be in [0, 2^63), got -1"), (2 ** 63, "must be in [0, 2^63)"),
              (2 ** 64 + 1, "must be in [0, 2^63)"), (1.5, "must be an integer seed, got 1.5"),
              (True, "must be an integer seed, got True"), ("7", "must be an integer seed")]


@pytest.mark.parametrize("seed, rule", SEED_CASES, ids=[repr(s) for s, _ in SEED_CASES])
def test_a_seed_outside_0_to_2_63_is_refused_by_space_and_search(seed, rule):
    from swarm_jax.search.strategies import Strategy
    from swarm_jax.space import Axis, Space

    _raises(lambda: Space(axes=(Axis("gains.c1", 0, 1, num=2),), seed=seed),
            f"sweep.space.seed {rule}")
    _raises(lambda: Strategy(seed=seed).check(2), f"search.seed {rule}")


def test_the_largest_seed_is_a_seed():
    S.make_batch(S.ScenarioSpec(), 2 ** 63 - 1, 1)
    Strategy = __import__("swarm_jax.search.strategies", fromlist=["Strategy"]).Strategy
    Strategy(seed=2 ** 63 - 1).check(2)


EMPTY_DIR_CASES = ["hydra.run.dir=", "hydra.run.dir=''", 'hydra.run.dir=""', "hydra.run.dir= ",
                   "++hydra.run.dir=", "hydra.sweep.dir="]


@pytest.mark.parametrize("arg", EMPTY_DIR_CASES)
def test_an_empty_output_directory_is_refused(arg):
    from swarm_jax.cli import empty_output_dir

    line = empty_output_dir(["gains.c1=0.5", arg])
    key = arg.lstrip("+").split("=")[0]
    assert line is not None and line.startswith(f"{key} must name a directory"), line
    assert empty_output_dir(["hydra.run.dir=out", "gains.c1="]) is None


# ------------------------------------------------------------------------------------------
# 5b. conditions (constraints, --where): parsed, never run; the construct named

CONDITION_CASES = [
    ("gains.nosuch > 1", "is refused: unknown name 'gains.nosuch'"),
    ("gains.c1 <", "cannot be parsed (invalid syntax)"),
    ("gains.c1 + 1", "is not a condition: it gives float64 values"),
    ("gains.c1 == 'a'", "is refused: the string 'a': no strings here"),
    ("().__class__.__base__.__subclasses__()", "is refused: a call of ().__class__.__base__"),
    ("__import__('os').system('touch MARKER') == 0", "is refused: a call of __import__('os')"),
    ("gains.c1.__class__ == 0", "is refused: unknown name 'gains.c1.__class__'"),
    ("(lambda: 0)() == 0", "is refused: a call of lambda: 0"),
    ("[x for x in (1,)] == 0", "is refused: comprehension is not part of the language"),
    ("gains.c1[0] > 0", "is refused: subscript is not part of the language"),
    ("f'{gains.c1}' == 0", "is refused: f-string is not part of the language"),
    ("abs(x=gains.c1) > 0", "is refused: keyword arguments in the call of abs"),
    ("max(*gains.c1) > 0", "is refused: starred arguments in the call of max"),
    ("open('MARKER') == 0", "is refused: a call of open"),
    ("gains.c1 > @limit", "is refused: '@' (a variable of the caller) is not part of"),
]


@pytest.mark.parametrize("text, reason", CONDITION_CASES, ids=[t for t, _ in CONDITION_CASES])
def test_a_constraint_outside_the_language_is_refused_naming_the_construct(text, reason,
                                                                           tmp_path):
    from swarm_jax.space import Axis, Space

    marker = tmp_path / "ran"
    text = text.replace("MARKER", str(marker))
    _raises(lambda: Space(axes=(Axis("gains.c1", 0, 1, num=2),), constraints=(text,)),
            f"sweep.space.constraints: {text!r} {reason}")
    assert not marker.exists()


WHERE_CASES = [c for c in CONDITION_CASES if "the string" not in c[1]] + [
    ("escaped == @__builtins__", "is refused: '@' (a variable of the caller)"),
    ("scenario.name == 'u_trap' + 'x'", "is refused: the string 'u_trap' outside a comparison"),
    ("scenario.name in scenario.name", "is refused: 'in' needs a bracketed list of literals"),
]


@pytest.mark.parametrize("text, reason", WHERE_CASES, ids=[t for t, _ in WHERE_CASES])
def test_a_where_outside_the_language_is_refused_naming_the_construct(text, reason, tmp_path):
    import pandas as pd

    from swarm_jax.cli.replay import where_mask

    marker = tmp_path / "ran"
    text = text.replace("MARKER", str(marker))
    df = pd.DataFrame({"gains.c1": [0.5, 1.0], "escaped": [0.0, 1.0],
                       "scenario.name": ["u_trap", "wall"]})
    _raises(lambda: where_mask(df, text), f"--where: {text!r} {reason}")
    assert not marker.exists()


# ------------------------------------------------------------------------------------------
# 6. Hydra's own errors (composition), refused by swarm_jax.cli.refusal as the apps do

HYDRA_CASES = [
    ("sim", "gains.c1=abc", "gains.c1: Value 'abc' of type 'str' could not be converted to Float"),
    ("sim", "sim.n_steps=abc", "sim.n_steps: Value 'abc' of type 'str' could not be converted"),
    ("sim", "sim.n_steps=1.5", "sim.n_steps: Value '1.5' of type 'float' could not be"),
    ("sim", "model.rotation=maybe", "model.rotation: Value 'maybe' is not a valid bool"),
    ("sim", "sim=3", "sim: Invalid type assigned: int is not a subclass of SimConfig"),
    ("sim", "nosuchkey=1", "nosuchkey: Key 'nosuchkey' not in 'SimAppConfig'"),
    ("sim", "gains.nosuch=1", "gains.nosuch: Key 'nosuch' not in 'GainsConfig'"),
    ("sim", "model=nosuch", "model=nosuch: no such option of the config group 'model'; "
                            "options: escape_unlimited, paper_calibrated, paper_literal"),
    ("sim", "gains=nosuch", "gains=nosuch: no such option of the config group 'gains'"),
    ("sim", "scenario=nosuch", "scenario=nosuch: no such option of the config group "
                               "'scenario'; options: clutter,"),
    ("sim", "gains.c1", "override 'gains.c1' does not parse: missing EQUAL"),
    ("sim", "gains.c1=[1,2", "override 'gains.c1=[1,2' does not parse"),
    ("sim", "+gains.c1=3", "Could not append to config. An item is already at 'gains.c1'."),
    ("swarm_sweep", "sweep=nosuch", "sweep=nosuch: no such option of the config group 'sweep'"),
    ("swarm_sweep", "execution.progress=maybe", "execution.progress: Value 'maybe' is not a "
                                                "valid bool"),
    ("swarm_sweep", "shard.count=two", "shard.count: Value 'two' of type 'str' could not be"),
    ("swarm_search", "search=nosuch", "search=nosuch: no such option of the config group "
                                      "'search'"),
    ("swarm_search", "search_study=nosuch", "search_study=nosuch: no such option"),
    ("swarm_calibrate", "calibration.top=many", "calibration.top: Value 'many' of type 'str'"),
]


@pytest.mark.parametrize("app, override, message", HYDRA_CASES,
                         ids=[f"{a}:{o}" for a, o, _ in HYDRA_CASES])
def test_hydra_composition_errors_are_refused_in_one_line(app, override, message):
    with pytest.raises(Exception) as info:
        _compose(app, override)
    line = refusal(info.value)
    assert line is not None and line.startswith(message), line
    assert "\n" not in line


def test_an_interpolation_error_names_the_key():
    cfg = _compose("sim", "scenario.name=${nosuch}")
    with pytest.raises(Exception) as info:
        C.build(cfg)
    assert refusal(info.value) == "scenario.name: Interpolation key 'nosuch' not found"


def test_a_bug_is_not_refused_as_bad_input():
    assert refusal(ZeroDivisionError("division by zero")) is None
    assert refusal(OSError("no file named")) is None  # an OSError that names no file


# ------------------------------------------------------------------------------------------
# 7. the command lines: one line on stderr, exit status 2 (the Hydra apps all started at
#    once: each is a Python start of 2-3 s; the argparse apps' main(argv), which their console
#    scripts exit with, run in this process meanwhile)

APPS = {"sim": "swarm_jax.cli.sim", "sweep": "swarm_jax.cli.sweep",
        "merge": "swarm_jax.cli.merge", "report": "swarm_jax.cli.report",
        "replay": "swarm_jax.cli.replay",
        "search": "swarm_jax.cli.search", "calibrate": "swarm_jax.cli.calibrate"}


def _cli_cases(tmp: str):
    """``(app, args, what stderr must start with, status, env)`` per case; ``{tmp}`` marks a
    path in the test's directory."""
    return {
        "sim_type": ("sim", ["gains.c1=abc"], "error: gains.c1: Value 'abc'", 2, {}),
        "sim_group": ("sim", ["model=nosuch"], "error: model=nosuch: no such option", 2, {}),
        "sim_rule": ("sim", ["gains.c1=3.0"], "error: gains.c1 must be < gains.c2", 2, {}),
        "sim_run_dir": ("sim", ["hydra.run.dir=/proc/x"],
                        "error: cannot use /proc/x (hydra.run.dir): No such file", 2, {}),
        "sim_points": ("sim", ["scenario.family=custom", "scenario.name=x",
                               "scenario.robots=[1,2,3,4]", "scenario.obstacles=[]",
                               "scenario.target=[5,5]"],
                       "error: scenario.robots must be a list of [x, y] points", 2, {}),
        "sim_full_error": ("sim", ["gains.c1=abc"], "", 1, {"HYDRA_FULL_ERROR": "1"}),
        "sweep_group": ("sweep", ["sweep=nosuch"], "error: sweep=nosuch: no such option", 2, {}),
        "sweep_cpu_devices": ("sweep", ["execution.cpu_devices=-3"],
                              "error: execution.cpu_devices must be >= 0", 2, {}),
        "sweep_damaged_manifest": ("sweep", ["sweep=ci_smoke", "sim.n_steps=100",
                                             "sweep.scenarios=[{name:p,family:paper_wall}]",
                                             "execution.cpu_devices=0",
                                             f"hydra.run.dir={tmp}/garbage"],
                                   f"error: {tmp}/garbage/manifest.json is damaged", 2, {}),
        "report_empty_manifest": ("report", [f"{tmp}/empty"],
                                  f"error: {tmp}/empty/manifest.json is damaged: the file is "
                                  "empty", 2, {}),
        "report_garbage_parquet": ("report", [f"{tmp}/results.parquet"],
                                   f"error: {tmp}/results.parquet is damaged: not a readable "
                                   "Parquet", 2, {}),
        "merge_damaged_shard": ("merge", [f"{tmp}/multi"],
                                f"error: {tmp}/multi/shard0/manifest.json is damaged", 2, {}),
        "merge_missing": ("merge", [f"{tmp}/nowhere"], f"error: {tmp}/nowhere does not exist",
                          2, {}),
        # a received study whose manifest's constraint is a payload: refused, never run
        "replay_payload_manifest": ("replay", [f"{tmp}/payload", "--variant", "0"],
                                    PAYLOAD_REFUSAL.format(d=f"{tmp}/payload"), 2, {}),
        "report_payload_manifest": ("report", [f"{tmp}/payload"],
                                    PAYLOAD_REFUSAL.format(d=f"{tmp}/payload"), 2, {}),
        "merge_payload_shard": ("merge", [f"{tmp}/payload_multi"],
                                PAYLOAD_REFUSAL.format(d=f"{tmp}/payload_multi/shard0"), 2, {}),
        "sweep_resume_payload": ("sweep", ["sweep=ci_smoke", "execution.cpu_devices=0",
                                           f"hydra.run.dir={tmp}/payload"],
                                 PAYLOAD_REFUSAL.format(d=f"{tmp}/payload"), 2, {}),
        "search_group": ("search", ["search=nosuch"], "error: search=nosuch: no such option",
                         2, {}),
        "calibrate_cpu_devices": ("calibrate", ["execution.cpu_devices=-1"],
                                  "error: execution.cpu_devices must be >= 0", 2, {}),
        "sim_empty_run_dir": ("sim", ["hydra.run.dir="],
                              "error: hydra.run.dir must name a directory, got ''", 2, {}),
        "sweep_empty_run_dir": ("sweep", ["hydra.run.dir=''"],
                                "error: hydra.run.dir must name a directory", 2, {}),
        "calibrate_left": ("calibrate", ["calibration.left=west"],
                           "error: calibration.left must be one of ['turn', 'figure']", 2, {}),
    }


PAYLOAD_REFUSAL = ("error: {d}/manifest.json is damaged: definition.sweep.space.constraints[0]: "
                   "\"__import__('os').system('touch ")


def _payload_manifest(marker: str) -> bytes:
    """A manifest of the structure swarm-sweep writes, its recorded constraint a payload."""
    import json

    return json.dumps({
        "study": "received", "study_id": "0123456789abcdef", "shard": {"count": 1, "index": 0},
        "execution": {"chunk_size": 64}, "n_points": 1, "n_scenarios": 1,
        "readings": ["paper_calibrated"], "complete": True, "timing": [], "chunks": {},
        "definition": {"sweep": {"name": "received", "space": {
            "axes": [], "constraints": [f"__import__('os').system('touch {marker}') == 0"]}}},
    }).encode()


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    payload = _payload_manifest(f"{tmp}/payload_ran")
    for name, data in (("garbage", b"\x00\xff not json {"), ("empty", b""),
                       ("multi/shard0", b'{"study": '), ("payload", payload),
                       ("payload_multi/shard0", payload)):
        (tmp / name).mkdir(parents=True)
        (tmp / name / "manifest.json").write_bytes(data)
    (tmp / "results.parquet").write_bytes(b"PAR1 no table PAR1")
    procs, out = {}, {}
    cases = _cli_cases(str(tmp))
    for name, (app, args, *_, env) in cases.items():
        if app not in HYDRA_APPS:
            continue
        run_dir = [f"hydra.run.dir={tmp}/run_{name}"]
        environ = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
        procs[name] = subprocess.Popen(
            [sys.executable, "-m", APPS[app], *run_dir, *args], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env={**environ, **env}, cwd=tmp)
    for name, (app, args, *_, env) in cases.items():
        if app not in HYDRA_APPS:
            assert not env  # (no argparse case sets its environment)
            out[name] = _argparse_app(APPS[app], args, cwd=tmp)
    for name, p in procs.items():
        stdout, stderr = p.communicate(timeout=300)  # read while it runs: a full pipe blocks
        out[name] = (p.returncode, stdout, stderr)
    return str(tmp), out


HYDRA_APPS = ("sim", "sweep", "search", "calibrate")


def _argparse_app(module: str, args, cwd):
    """``(status, stdout, stderr)`` of an argparse app's ``main(args)`` run in this process in
    ``cwd``, ``HYDRA_FULL_ERROR`` unset: the status its console script exits with, and on
    stderr what a process would show there too (log records of WARNING and above, as logging's
    last-resort handler prints them; warnings; the traceback of an uncaught exception)."""
    import contextlib
    import importlib
    import io
    import logging
    import traceback
    import warnings

    main = importlib.import_module(module).main
    stdout, stderr = io.StringIO(), io.StringIO()
    handler = logging.StreamHandler(stderr)
    handler.setLevel(logging.WARNING)
    root, here, full = logging.getLogger(), os.getcwd(), os.environ.pop("HYDRA_FULL_ERROR", None)
    root.addHandler(handler)
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr), \
                warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            try:
                status = main(list(args))
            except SystemExit as e:
                status = e.code if isinstance(e.code, int) else 1
            except Exception:  # noqa: BLE001 -- what the process would print and exit with
                traceback.print_exc(file=stderr)
                status = 1
        for w in caught:
            stderr.write(warnings.formatwarning(w.message, w.category, w.filename, w.lineno))
    finally:
        os.chdir(here)
        root.removeHandler(handler)
        if full is not None:
            os.environ["HYDRA_FULL_ERROR"] = full
    return status, stdout.getvalue(), stderr.getvalue()


@pytest.mark.parametrize("name", list(_cli_cases("{tmp}")))
def test_the_command_line_refuses_in_one_line_with_status_2(name, cli_results):
    tmp, out = cli_results
    _, _, start, status, env = _cli_cases(tmp)[name]
    rc, stdout, stderr = out[name]
    if env.get("HYDRA_FULL_ERROR"):  # developers keep the full trace
        assert rc == status and "Traceback" in stderr and "ConfigCompositionException" in stderr
        return
    assert rc == status, stderr
    assert stderr.startswith(start), stderr
    assert stderr.count("\n") == 1 and stderr.endswith("\n"), stderr  # one line
    assert "Traceback" not in stdout + stderr


def test_a_manifest_nested_too_deeply_is_damaged(tmp_path):
    from swarm_jax.sweep import read_manifest

    (tmp_path / "manifest.json").write_text("[" * 100_000 + "]" * 100_000)
    _raises(lambda: read_manifest(tmp_path), f"{tmp_path / 'manifest.json'} is damaged: its "
            "JSON is nested too deeply")


def test_no_payload_of_a_received_manifest_ran(cli_results):
    tmp, out = cli_results
    assert all(out[name][0] == 2 for name in out if "payload" in name)
    assert not os.path.exists(f"{tmp}/payload_ran")
    assert not os.path.exists(f"{tmp}/payload_multi/results.parquet")


def test_a_refused_sweep_leaves_the_damaged_directory_alone(cli_results):
    tmp, _ = cli_results
    files = sorted(p.name for p in (os.scandir(f"{tmp}/garbage")))
    assert files == ["manifest.json", "sweep.log"]  # Hydra's job log, nothing of the study
    with open(f"{tmp}/garbage/manifest.json", "rb") as f:
        assert f.read() == b"\x00\xff not json {"


def test_an_empty_output_directory_writes_nothing_where_the_command_ran(cli_results):
    tmp, out = cli_results
    assert out["sim_empty_run_dir"][0] == 2 and out["sweep_empty_run_dir"][0] == 2
    assert not os.path.exists(f"{tmp}/.hydra") and not os.path.exists(f"{tmp}/metrics.json")
    assert not os.path.exists(f"{tmp}/manifest.json")


# ------------------------------------------------------------------------------------------
# 8. stored files: runs (trajectory.nc and its checksum), tables, manifests, swarm-report

def _stored_run(path):
    """A stored run of a small scene and a made-up trajectory (the store only moves arrays)."""
    from swarm_jax import store
    from swarm_jax.rollout import Trajectory

    scn = sj.from_points(ROBOTS, [(50.0, 50.0)], (100.0, 100.0))
    rng = np.random.default_rng(0)
    traj = Trajectory(*(rng.standard_normal((6, 4)).astype(np.float32) if k != "t" else
                        np.arange(1, 7, dtype=np.float32) for k in ("t", "px", "py", "vx", "vy")))
    return store.write(store.trajectory_dataset(scn, traj, title="t", config="a: 1"), path)


def _flip(offset):
    def damage(data):
        b = bytearray(data)
        b[offset] ^= 0x10
        return bytes(b)
    return damage


RUN_DAMAGE = {
    "truncated to 0 bytes": (lambda d: b"", "does not match its checksum"),
    "truncated to 10 bytes": (lambda d: d[:10], "does not match its checksum"),
    "truncated by half": (lambda d: d[: len(d) // 2], "does not match its checksum"),
    "last byte cut": (lambda d: d[:-1], "does not match its checksum"),
    "a byte appended": (lambda d: d + b"\x00", "does not match its checksum"),
    "magic flipped": (_flip(0), "does not match its checksum"),
    "header flipped": (_flip(40), "does not match its checksum"),
    "attribute text flipped": (lambda d: d.replace(b"a: 1", b"a: 7"),
                               "does not match its checksum"),
    "data flipped": (_flip(-3), "does not match its checksum"),
    "data in the middle flipped": (lambda d: _flip(len(d) * 3 // 4)(d),
                                   "does not match its checksum"),
}
SUMS_DAMAGE = {
    "checksum missing": (None, "has no checksum (trajectory.nc.sha256 is missing)"),
    "checksum empty": (b"", "expected a SHA-256 and the file name"),
    "checksum short": (b"abc  trajectory.nc\n", "expected a SHA-256 and the file name"),
    "checksum of another file": (b"0" * 64 + b"  trajectory.nc\n", "does not match its "
                                                                    "checksum"),
    "checksum not text": (b"\xff\xfe" * 40, "not a readable checksum"),
}


@pytest.mark.parametrize("name", list(RUN_DAMAGE) + list(SUMS_DAMAGE))
def test_a_damaged_stored_run_is_refused_naming_the_file(tmp_path, name):
    from swarm_jax import store

    path = _stored_run(tmp_path / "trajectory.nc")
    store.read(tmp_path)  # the stored run reads back
    sums = store.checksum_path(path)
    if name in RUN_DAMAGE:
        damage, message = RUN_DAMAGE[name]
        path.write_bytes(damage(path.read_bytes()))
        where = path
    else:
        data, message = SUMS_DAMAGE[name]
        sums.unlink() if data is None else sums.write_bytes(data)
        where = sums if "readable checksum" in message or "SHA-256" in message else path
    with pytest.raises(store.StoreError, match="^" + re.escape(f"{where}")) as info:
        store.read(tmp_path)
    assert message in str(info.value) and "\n" not in str(info.value)


def _foreign(tmp_path, df, name="results.parquet"):
    import pandas as pd

    path = tmp_path / name
    pd.DataFrame(df).to_parquet(path)
    return path


TABLE_CASES = {
    "one foreign column": ({"a": [1, 2]}, "lacks the columns ['reading', 'variant', 'point', "
                                          "'scenario.name', 'reached'] ..."),
    "no column": ({}, "lacks the columns ['reading', 'variant'"),
    "no reading": ({"variant": [0], "point": [0], "scenario.name": ["x"], "reached": [True],
                    "collisions": [0], "nonfinite": [False], "stalled": [False],
                    "formation_error": [0.0], "time_to_target": [1.0],
                    "min_pair_distance": [3.0]}, "lacks the columns ['reading']"),
    "metrics only": ({"reached": [True], "collisions": [0]}, "lacks the columns ['reading', "),
    "a study's labels without metrics": ({"reading": ["a"], "variant": [0], "point": [0],
                                          "scenario.name": ["x"]},
                                         "lacks the columns ['reached', 'collisions'"),
}


@pytest.mark.parametrize("name", TABLE_CASES)
@pytest.mark.parametrize("given", ["file", "directory"])
def test_a_foreign_results_table_is_refused_naming_the_file(tmp_path, name, given):
    from swarm_jax import results as R

    df, message = TABLE_CASES[name]
    path = _foreign(tmp_path, df)
    _raises(lambda: R.load(path if given == "file" else tmp_path),
            f"{path} is not a study's results table: it {message}")


TABLE_DAMAGE = {
    "first byte flipped": _flip(0), "a byte of the header flipped": _flip(5),
    "a byte in the middle flipped": lambda d: _flip(len(d) // 2)(d),
    "a byte of the footer flipped": _flip(-6), "the last byte flipped": _flip(-1),
    "truncated by half": lambda d: d[: len(d) // 2], "a byte appended": lambda d: d + b"\x00",
}


@pytest.mark.parametrize("name", list(TABLE_DAMAGE))
def test_a_changed_results_table_is_refused_by_its_checksum(tmp_path, name):
    from swarm_jax import files
    from swarm_jax import results as R

    path = tmp_path / "results.parquet"
    files.write_sealed(path, _study_table().to_parquet(index=False))  # as the apps write it
    assert R.load(tmp_path).equals(_study_table())
    path.write_bytes(TABLE_DAMAGE[name](path.read_bytes()))
    _raises(lambda: R.load(tmp_path), f"{path} is damaged: it does not match its checksum in "
                                      "results.parquet.sha256")
    _raises(lambda: R.load(path), f"{path} is damaged")


def _manifest(**change) -> bytes:
    import json

    m = {"study": "s", "study_id": "0123456789abcdef", "shard": {"count": 1, "index": 0},
         "execution": {"chunk_size": 64}, "n_points": 1, "n_scenarios": 1,
         "readings": ["paper_calibrated"], "complete": True, "timing": [], "chunks": {}}
    return json.dumps({**m, **change}).encode()


MANIFEST_SIZE_CASES = [
    (dict(n_points=10 ** 9), "1000000000 points x 1 scenarios x 1 readings = 1000000000 "
                             "variants, whose table would take about 477 GiB"),
    (dict(n_scenarios=10 ** 12), "1 points x 1000000000000 scenarios x 1 readings"),
    (dict(n_points=2 ** 14, n_scenarios=2 ** 14), "16384 points x 16384 scenarios"),
    (dict(n_points=10 ** 6, readings=[f"r{i}" for i in range(200)]),
     "1000000 points x 1 scenarios x 200 readings"),
    (dict(n_points=10 ** 30), "1000000000000000000000000000000 points"),
    (dict(n_points=0), "n_points and n_scenarios must be >= 1"),
    (dict(n_points=-5), "n_points and n_scenarios must be >= 1"),
    (dict(n_points=1.5), "'n_points' has the wrong type (float)"),
    (dict(n_points="1e9"), "'n_points' has the wrong type (str)"),
    (dict(n_scenarios=True), "'n_scenarios' has the wrong type (bool)"),
]


@pytest.mark.parametrize("change, message", MANIFEST_SIZE_CASES,
                         ids=[m[:40] for _, m in MANIFEST_SIZE_CASES])
def test_a_manifest_of_an_absurd_size_is_refused_before_allocating(tmp_path, change, message):
    from swarm_jax import results as R
    from swarm_jax.sweep import read_manifest

    (tmp_path / "manifest.json").write_bytes(_manifest(**change))
    _raises(lambda: read_manifest(tmp_path), f"{tmp_path / 'manifest.json'} is damaged: "
                                             f"{message}")
    _raises(lambda: R.load(tmp_path), f"{tmp_path / 'manifest.json'} is damaged")


REPORT_CASES = [(["--best", "-3"], "error: --best must be >= 1 (rows of best points), got -3"),
                (["--best", "0"], "error: --best must be >= 1 (rows of best points), got 0"),
                (["--best", "-1000000000000"], "error: --best must be >= 1")]


@pytest.mark.parametrize("args, message", REPORT_CASES, ids=[" ".join(a) for a, _ in REPORT_CASES])
def test_swarm_report_refuses_a_non_positive_best(tmp_path, args, message, capsys):
    from swarm_jax.cli import report

    assert report.main([str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err


@pytest.mark.parametrize("k", [0, -3, 2.5, True, "5"])
def test_best_points_takes_a_positive_row_count(k):
    import pandas as pd

    from swarm_jax import results as R

    summary = pd.DataFrame({"escape_rate": [1.0, 0.5], "formation_error_mean": [0.1, 0.2]})
    assert len(R.best_points(summary, 1)) == 1
    _raises(lambda: R.best_points(summary, k), "best_points: k (rows) must be a positive")


# ------------------------------------------------------------------------------------------
# 8b. a full disk or a read-only directory: every output written whole or not at all, the
#     failure refused in one line naming the file (simulated in-process: the write fails)

FAULTS = {"ENOSPC": "No space left on device", "EROFS": "Read-only file system",
          "EDQUOT": "Disk quota exceeded", "EACCES": "Permission denied",
          "EIO": "Input/output error"}


def _fail_writes(monkeypatch, errno_name, after=0):
    """Every write through swarm_jax.files fails with ``errno_name`` after ``after`` bytes (a
    disk that fills up midway leaves a partial temporary file)."""
    import errno

    from swarm_jax import files

    def write_all(f, data):
        f.write(data[:after])
        f.flush()
        raise OSError(getattr(errno, errno_name), FAULTS[errno_name])

    monkeypatch.setattr(files, "_write_all", write_all)


def _left(d):
    return sorted(p.name for p in d.rglob("*") if p.is_file())


@pytest.mark.parametrize("fault", list(FAULTS))
def test_a_failed_write_leaves_nothing_and_names_the_file(tmp_path, monkeypatch, fault):
    from swarm_jax import files

    (tmp_path / "old.json").write_text("the old file")
    _fail_writes(monkeypatch, fault, after=3)
    for name in ("metrics.json", "old.json"):
        with pytest.raises(OSError) as info:
            files.write_text(tmp_path / name, "{}")
        assert refusal(info.value) == f"cannot use {tmp_path / name}: {FAULTS[fault]}"
    assert _left(tmp_path) == ["old.json"]  # no 0-byte metrics.json, no temporary file
    assert (tmp_path / "old.json").read_text() == "the old file"  # the old one whole


def _study_table():
    import pandas as pd

    return pd.DataFrame({
        "reading": ["a"] * 4, "variant": range(4), "point": [0, 0, 1, 1],
        "scenario.name": ["s", "t"] * 2, "gains.c1": [0.1, 0.1, 0.5, 0.5],
        "reached": [True, False, True, True], "collisions": [0, 0, 1, 0],
        "nonfinite": [False] * 4, "stalled": [False] * 4, "formation_error": [1.0, 2, 3, 4],
        "time_to_target": [10.0, np.nan, 12, 13], "min_pair_distance": [5.0, 6, 7, 8]})


WRITERS = {
    "swarm-sim metrics.json": (lambda d: __import__("swarm_jax.files").files.write_text(
        d / "metrics.json", "{}"), "metrics.json"),
    "trajectory.nc": (lambda d: _stored_run(d / "trajectory.nc"), "trajectory.nc.sha256"),
    "manifest.json": (lambda d: __import__("swarm_jax.sweep").sweep.write_manifest(d, {}),
                      "manifest.json"),
    "a study's outputs": (lambda d: __import__("swarm_jax.outputs").outputs.write_outputs(
        d, _study_table(), "t"), "results.parquet.sha256"),
    "a figure": (lambda d: __import__("swarm_jax.files").files.write_figure(
        __import__("matplotlib.pyplot").pyplot.figure(), d / "trajectory.png"),
        "trajectory.png"),
    "a csv table": (lambda d: __import__("swarm_jax.files").files.write_table(
        _study_table(), d / "calibration.csv"), "calibration.csv"),
}


@pytest.mark.parametrize("fault", ["ENOSPC", "EROFS"])
@pytest.mark.parametrize("writer", list(WRITERS))
def test_every_writer_refuses_a_full_or_read_only_disk_in_one_line(tmp_path, monkeypatch,
                                                                  writer, fault):
    write, first = WRITERS[writer]
    _fail_writes(monkeypatch, fault)
    with pytest.raises(OSError) as info:
        write(tmp_path)
    assert refusal(info.value) == f"cannot use {tmp_path / first}: {FAULTS[fault]}"
    assert _left(tmp_path) == []  # nothing half-written for a later load to accept


def test_swarm_sim_on_a_full_disk_refuses_and_leaves_no_metrics(tmp_path, monkeypatch):
    from swarm_jax.cli import sim

    _fail_writes(monkeypatch, "ENOSPC", after=100)
    # the run's metrics made up (what is written is under test, not the simulation)
    metrics = sj.Metrics(**{k: np.float32(0) for k in sj.METRIC_NAMES})
    monkeypatch.setattr(sim, "simulate", lambda *_, **__: (metrics, None))
    cfg = _compose("sim", "scenario=paper_wall", "sim.n_steps=20", "sim.record_every=0")
    with pytest.raises(OSError) as info:
        sim.run(cfg, tmp_path)  # what swarm-sim runs (its refusal: the line below, status 2)
    line = refusal(info.value)
    assert line == f"cannot use {tmp_path / 'metrics.json'}: No space left on device", line
    assert _left(tmp_path) == []  # no 0-byte (or 100-byte) metrics.json


# ------------------------------------------------------------------------------------------
# 9. the count: distinct refused inputs, as docs/refusals.md states it

def _distinct_cases() -> set[tuple[str, str]]:
    """Every refused case of this file as ``(what receives it, the input)``: the same input to
    the same program or function counts once, however many tests read it (a command line's
    case and the in-process check of the same override are one case)."""
    cases: set[tuple[str, str]] = set()

    def add(surface, inputs):
        cases.update((surface, str(i)) for i in inputs)

    add("validate_params", map(_case_id, PARAM_CASES))
    add("validate_params", [f"gains.k_op={v!r}" for v in ("abc", None, True, 1 + 2j)])
    add("validate_params", ["a dict for params"])
    add("from_points", [repr(sorted(b.items())) for b, _ in POINT_CASES])
    add("python api", [n for n, _, _ in API_CASES])
    add("simulate", [m for _, m in SIMULATE_CASES])
    add("swarm-sim", [o for o, _ in BUILD_CASES])
    add("swarm-sweep", [o for o, _ in STUDY_CASES])
    add("swarm-sweep", [o for o, _ in EXECUTION_CASES])  # swarm-calibrate's: the same rules
    add("swarm-calibrate", [o for o, _ in CALIBRATION_CASES])
    add("seed", [repr(s) for s, _ in SEED_CASES])
    add("swarm-sim", [o for o, _ in MAP_CASES])
    add("maps.make_batch (occupancy)", [repr(sorted(b.items())) for b, _ in OCCUPANCY_CASES])
    add("map file", list(MAP_FILE_CASES))
    add("trajectory.nc", list(RUN_DAMAGE) + list(SUMS_DAMAGE))
    add("results.parquet", [f"{n} ({g})" for n in TABLE_CASES for g in ("file", "directory")])
    add("manifest.json", [repr(sorted(c.items())) for c, _ in MANIFEST_SIZE_CASES])
    add("results.parquet", list(TABLE_DAMAGE))
    add("swarm-report", [" ".join(a) for a, _ in REPORT_CASES])
    add("best_points", [repr(k) for k in (0, -3, 2.5, True, "5")])
    add("write (any output)", list(FAULTS))
    add("write", [f"{w} ({f})" for w in WRITERS for f in ("ENOSPC", "EROFS")])
    add("swarm-sim", ["a full disk"])
    add("hydra.run.dir", EMPTY_DIR_CASES)
    add("sweep.space.constraints", [t for t, _ in CONDITION_CASES])
    add("swarm-replay --where", [t for t, _ in WHERE_CASES])
    add("composition", [f"{a}:{o}" for a, o, _ in HYDRA_CASES])
    add("manifest.json", ["nested too deeply"])
    add("swarm-sim", ["scenario.name=${nosuch}"])
    surfaces = {"sim": "swarm-sim", "sweep": "swarm-sweep", "calibrate": "swarm-calibrate",
                "report": "swarm-report", "merge": "swarm-sweep-merge",
                "replay": "swarm-replay", "search": "swarm-search"}
    hydra = {f"{a}:{o}" for a, o, _ in HYDRA_CASES}
    for app, args, _, status, _ in _cli_cases("{tmp}").values():
        if status != 2:
            continue  # HYDRA_FULL_ERROR: a developer's traceback, not a refusal
        key = " ".join(args)
        if f"{app}:{key}" in hydra or "hydra.run.dir=" in key and key in EMPTY_DIR_CASES:
            continue
        cases.add((surfaces.get(app, app), key))
    return cases


def test_the_battery_counts_at_least_450_distinct_cases_as_the_doc_says():
    n = len(_distinct_cases())
    with open(os.path.join(os.path.dirname(__file__), "..", "docs", "refusals.md")) as f:
        doc = f.read()
    stated = re.search(r"(\d+) distinct refused inputs", doc)
    assert stated is not None, "docs/refusals.md must state the count"
    assert int(stated.group(1)) == n, f"docs/refusals.md states {stated.group(1)}, the file has {n}"
    assert n >= 450, n
