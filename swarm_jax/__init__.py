"""swarm_jax: batched JAX simulator of the rotational-field swarm controller, for sweeps.

Implements *Path Planning for a Formation of Autonomous Robots in an Unknown Environment Using
Artificial Force Fields* (see ``docs/readings.md`` for how each equation is read).

Layers, from the bottom: the force laws (:mod:`swarm_jax.fields`), the control law
(:mod:`swarm_jax.controller`), the functional core ``init`` / ``step``
(:mod:`swarm_jax.swarm`), rollouts with metrics reduced in the scan (:func:`simulate`,
:func:`make_rollout`), and the sweep engine (:mod:`swarm_jax.sweep`).
"""

from swarm_jax.controller import PAPER as PAPER_CONTROLLER
from swarm_jax.controller import Controller
from swarm_jax.metrics import METRIC_NAMES, Metrics
from swarm_jax.params import (
    DEFAULT_MODEL,
    ESCAPE_UNLIMITED,
    LIMITS,
    PAPER_CALIBRATED,
    PAPER_LITERAL,
    Gains,
    Limits,
    MetricParams,
    ModelOptions,
    Params,
    SimOptions,
    SimParams,
    limits_name,
    validate_params,
)
from swarm_jax.rollout import LANES, Trajectory, make_rollout, simulate
from swarm_jax.scenarios import (
    FAMILIES,
    PAPER_CASES,
    Scenario,
    ScenarioSpec,
    from_points,
    make_batch,
    make_scenario,
    pad,
    paper_u_trap,
    paper_wall,
    stack,
    take,
)
from swarm_jax.swarm import State, init, make_step, make_swarm, step

__version__ = "0.2.0"

__all__ = [
    "Controller", "DEFAULT_MODEL", "ESCAPE_UNLIMITED", "FAMILIES", "Gains", "LANES", "LIMITS",
    "Limits", "METRIC_NAMES", "MetricParams", "Metrics", "ModelOptions", "PAPER_CALIBRATED",
    "PAPER_CASES", "PAPER_CONTROLLER", "PAPER_LITERAL", "Params", "Scenario", "ScenarioSpec",
    "SimOptions", "SimParams", "State", "Trajectory", "from_points", "init", "limits_name",
    "make_batch", "make_rollout", "make_scenario", "make_step", "make_swarm", "pad",
    "paper_u_trap", "paper_wall", "simulate", "stack", "step", "take", "validate_params",
]
