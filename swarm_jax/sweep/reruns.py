"""The variants whose neighbour lists overflowed, rerun with the capacities they outgrew
doubled."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from swarm_jax import neighbours as N
from swarm_jax import scenarios as S
from swarm_jax.controller import PAPER, Controller
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import (
    ModelOptions,
    Params,
    SimOptions,
)
from swarm_jax.rollout import LANES
from swarm_jax.sweep.program import _chunk_program
from swarm_jax.sweep.study import StudyError


def _rerun_overflows(host: dict, overflow: np.ndarray, v: np.ndarray, model: ModelOptions,
                     sim: SimOptions, swept: tuple[str, ...], devices: tuple, base: Params,
                     pts: dict, scn: S.Scenario, n_s: int, controller: Controller = PAPER,
                     own=None) -> int:
    """Rerun the variants of a chunk whose neighbour lists overflowed (``overflow`` ``(C,)``,
    the bits of :data:`swarm_jax.neighbours.OVERFLOW`) with the capacities they outgrew
    doubled, until none overflows; their rows of ``host`` are replaced in place. A variant's
    bits do not depend on its batch nor on capacities it does not outgrow, so a rerun gives the
    numbers a run with the larger capacities from the start would give. Returns the number
    of variant reruns."""
    reruns = 0
    bits = overflow.astype(np.int64)
    while bits.any():
        todo = np.flatnonzero(bits)
        flags = int(np.bitwise_or.reduce(bits[todo]))
        grown = N.grow(sim.capacities, flags, scn.n_robots, scn.n_obstacles)
        skin = sim.neighbour_skin * (2.0 if flags & N.OVERFLOW["skin"] else 1.0)
        if grown == sim.capacities and skin == sim.neighbour_skin:
            raise StudyError(f"neighbour lists overflow at their largest capacities "
                             f"({sim.capacities}), flags {flags}")
        sim = dataclasses.replace(sim, capacities=grown, neighbour_skin=skin)
        fn, _, bat = _chunk_program(model, sim, swept, devices, controller)
        block = len(devices) * LANES
        size = math.ceil(len(todo) / block) * block
        vt = v[todo]
        vp = np.concatenate([vt, np.full(size - len(vt), vt[-1])])
        out, again = fn(base, pts, scn, jax.device_put(jnp.asarray(vp // n_s, jnp.int32), bat),
                        jax.device_put(jnp.asarray(vp % n_s, jnp.int32), bat), own)
        for f in METRIC_NAMES:
            host[f][todo] = np.asarray(getattr(out, f))[: len(todo)]
        reruns += len(todo)
        bits = np.zeros_like(bits)
        bits[todo] = np.asarray(again)[: len(todo)]
    return reruns
