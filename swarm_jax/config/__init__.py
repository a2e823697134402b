"""Typed Hydra configs (structured schemas) and their conversion to the simulator's inputs.

The packaged YAML files (``swarm_jax/conf/``: the app configs and the groups ``model/``,
``gains/``, ``scenario/``, ``sweep/``, ...) are merged onto these dataclasses, so a wrong type
or an unknown key fails at composition, naming the key.
Value rules (``c1 < c2``, positive radii, ...) are checked by :func:`build`, before anything
compiles, and raise :class:`ConfigError` naming the key and the rule.

Modules, one idea each: :mod:`~swarm_jax.config.schemas` (the typed schemas),
:mod:`~swarm_jax.config.register` (the packaged configs' location, resolvers and stored app
schemas), :mod:`~swarm_jax.config.convert` (a config into options, parameters and scenarios)
and :mod:`~swarm_jax.config.sweeps` (a ``swarm-sweep`` config into a study and its execution).
Every public name is importable from ``swarm_jax.config``.
"""

from swarm_jax.config.convert import (
    Built,
    ConfigError,
    build,
    dtype_of,
    map_spec,
    model_options,
    params,
    scenario_spec,
    scenarios,
    sim_options,
)
from swarm_jax.config.convert import _plain as _plain  # the apps' and search's dict of a node
from swarm_jax.config.register import (
    CONFIG_DIR,
    CONFIG_MODULE,
    CONFIG_PATH,
    compose,
    cores,
    group_help,
    register_calibrate_configs,
    register_configs,
    register_resolvers,
    register_sweep_configs,
)
from swarm_jax.config.schemas import (
    MAP_KEYS,
    AxisConfig,
    CalibrateAppConfig,
    CalibrationConfig,
    ExecutionConfig,
    GainsConfig,
    MetricConfig,
    ModelConfig,
    ReadingConfig,
    ScenarioConfig,
    ShardConfig,
    SimAppConfig,
    SimConfig,
    SpaceConfig,
    StudyConfig,
    SweepAppConfig,
    schema,
)
from swarm_jax.config.sweeps import ID_NODES, LATE_KEYS, execution, id_definition, space_of, study

# The modules first: pdoc lists as submodules of a package only the names in its __all__.
__all__ = [
    "convert", "register", "schemas", "sweeps",
    "AxisConfig", "Built", "CONFIG_DIR", "CONFIG_MODULE", "CONFIG_PATH", "CalibrateAppConfig",
    "CalibrationConfig", "ConfigError", "ExecutionConfig", "GainsConfig", "ID_NODES",
    "LATE_KEYS", "MAP_KEYS", "MetricConfig", "ModelConfig", "ReadingConfig", "ScenarioConfig",
    "ShardConfig", "SimAppConfig", "SimConfig", "SpaceConfig", "StudyConfig", "SweepAppConfig",
    "build", "compose", "cores", "dtype_of", "execution", "group_help", "id_definition", "map_spec",
    "model_options", "params", "register_calibrate_configs", "register_configs",
    "register_resolvers", "register_sweep_configs", "scenario_spec", "scenarios", "schema",
    "sim_options", "space_of", "study",
]
