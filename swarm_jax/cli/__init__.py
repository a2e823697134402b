"""Command-line apps (Hydra): ``swarm-sim``, ``swarm-sweep``, ``swarm-sweep-merge``."""

from __future__ import annotations

import functools
import logging
import sys

from swarm_jax.errors import SwarmJaxError

log = logging.getLogger("swarm_jax")


def quiet_jax() -> None:
    """Hydra's job logging sets the root logger to INFO; JAX's backend probing is noise there."""
    for name in ("jax._src.xla_bridge", "jax._src.dispatch", "absl"):
        logging.getLogger(name).setLevel(logging.WARNING)


def refuse_bad_config(task):
    """Turn refused input (:class:`SwarmJaxError`) into one clear line on stderr, status 2."""

    @functools.wraps(task)
    def wrapped(*args, **kwargs):
        quiet_jax()
        try:
            return task(*args, **kwargs)
        except SwarmJaxError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)

    return wrapped
