"""Where the packaged configs are, the OmegaConf resolvers their YAML files use, and the
app schemas stored in Hydra's ConfigStore."""

from __future__ import annotations

import textwrap
from pathlib import Path

from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from swarm_jax.compiling import cores  # not the sweep package: swarm-sim never imports it
from swarm_jax.config.schemas import CalibrateAppConfig, SimAppConfig, SweepAppConfig

#: Python package holding the Hydra configs; it ships in the wheel with every YAML file.
CONFIG_MODULE = "swarm_jax.conf"
#: What the apps pass to ``hydra.main(config_path=...)``: found wherever the package is
#: installed (editable or not), whatever the working directory.
CONFIG_PATH = f"pkg://{CONFIG_MODULE}"
#: The same directory on disk, for ``hydra.initialize_config_dir(config_dir=str(CONFIG_DIR))``.
CONFIG_DIR = Path(__file__).resolve().parents[1] / "conf"


def group_help(choices) -> str:
    """The config groups of an app's ``--help``, one line each: the group, its current choice
    and every option Hydra can find for it (packaged, or added by ``hydra.searchpath``).

    ``choices`` is ``hydra.runtime.choices`` (group -> choice) of the composed app config, so
    the list holds exactly the groups the app's defaults list uses (Hydra's own groups, which
    ``--hydra-help`` lists, left out)."""
    groups = sorted(g for g in choices if g != "hydra" and not g.startswith("hydra/"))
    hydra_ = GlobalHydra.instance()
    wg = max(map(len, groups), default=0)
    wc = max((len(str(choices[g])) for g in groups), default=0)
    lines = []
    for g in groups:
        if hydra_.is_initialized():
            options = sorted(hydra_.config_loader().get_group_options(g))
        else:
            options = sorted(p.stem for p in (CONFIG_DIR / g).glob("*.yaml"))
        lead = f"  {g:<{wg}} = {str(choices[g]):<{wc}}  options: "
        lines += textwrap.wrap(", ".join(options), width=100, initial_indent=lead,
                               subsequent_indent=" " * len(lead), break_on_hyphens=False)
    return "\n".join(lines)


def register_resolvers() -> None:
    """The OmegaConf resolvers the packaged YAML files use: ``swarm_jax.cores`` and
    ``swarm_jax.group_help`` (:func:`cores`, :func:`group_help`)."""
    for name, fn in (("swarm_jax.cores", cores), ("swarm_jax.group_help", group_help)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)


def register_configs() -> None:
    """Store the app schema of ``swarm-sim`` so its YAML file can name it in its defaults list
    (the group files are typed through it: no per-group schema entry shows up as an option)."""
    register_resolvers()
    ConfigStore.instance().store(name="sim_schema", node=SimAppConfig)


def register_sweep_configs() -> None:
    register_configs()
    ConfigStore.instance().store(name="sweep_schema", node=SweepAppConfig)


def register_calibrate_configs() -> None:
    register_configs()
    ConfigStore.instance().store(name="calibrate_schema", node=CalibrateAppConfig)


def compose(config_name: str, *overrides: str, return_hydra_config: bool = False):
    """The config the app ``config_name`` composes from ``overrides``, as its command line
    would, without running it: ``sim`` (``swarm-sim``), ``swarm_sweep``, ``swarm_calibrate``,
    ``swarm_search`` or ``search_trial``. For notebooks, scripts and tests::

        study = C.study(C.compose("swarm_sweep", "sweep=ci_smoke", "sim.n_steps=2000"))

    Every app's schema is stored first (:func:`register_configs` and its siblings), so any of
    them composes. Outside a running Hydra app only (Hydra holds one config search at a
    time); a wrong key or type raises Hydra's error naming it."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from swarm_jax.search.config import register_search_configs  # it imports this package

    register_sweep_configs()
    register_calibrate_configs()
    register_search_configs()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides),
                             return_hydra_config=return_hydra_config)
