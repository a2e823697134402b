"""swarm_jax: batched JAX simulator of the rotational-field swarm controller, for sweeps."""

from swarm_jax.metrics import METRIC_NAMES, Metrics
from swarm_jax.params import (
    DEFAULT_MODEL,
    PAPER_LITERAL,
    Gains,
    MetricParams,
    ModelOptions,
    Params,
    SimOptions,
    SimParams,
    validate_params,
)
from swarm_jax.rollout import Trajectory, make_rollout, simulate
from swarm_jax.scenarios import Scenario, ScenarioSpec, make_batch, paper_u_trap, paper_wall

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_MODEL", "PAPER_LITERAL", "METRIC_NAMES", "Gains", "MetricParams", "Metrics",
    "ModelOptions", "Params", "Scenario", "ScenarioSpec", "SimOptions", "SimParams",
    "Trajectory", "make_batch", "make_rollout", "paper_u_trap", "paper_wall", "simulate",
    "validate_params",
]
