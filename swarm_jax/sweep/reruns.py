"""The variants whose neighbour lists overflowed, rerun with the capacities they outgrew
doubled."""

from __future__ import annotations

import math

import numpy as np

from swarm_jax import neighbours as N
from swarm_jax import scenarios as S
from swarm_jax.controller import PAPER, Controller
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import (
    ModelOptions,
    Params,
    SimOptions,
    SwitchValues,
)
from swarm_jax.sweep.program import _chunk_program, variant_indices
from swarm_jax.sweep.study import ScenarioSet, StudyError


def _rerun_overflows(host: dict, overflow: np.ndarray, v: np.ndarray, model: ModelOptions,
                     sim: SimOptions, swept: tuple[str, ...], devices: tuple, base: Params,
                     pts: dict, batch: S.Scenario, scenarios: ScenarioSet, n_s: int,
                     controller: Controller = PAPER,
                     own=None, values: SwitchValues | None = None, n_steps=None) -> int:
    """Rerun the variants of a chunk whose neighbour lists overflowed (``overflow`` ``(C,)``,
    the bits of :data:`swarm_jax.neighbours.OVERFLOW`) under the project's one rerun policy
    (:func:`swarm_jax.neighbours.rerun_overflows`: the capacities they outgrew doubled, until
    none overflows); their rows of ``host`` are replaced in place. Returns the number of
    variant reruns; a study error when the lists cannot grow further. ``pts`` and ``batch``:
    the tables the chunk program took (:func:`swarm_jax.sweep.program.padded_tables`);
    ``scenarios``: the study's scenario set (its layout). ``model`` and
    ``values``: the chunk's program reading and value switches
    (:func:`swarm_jax.sweep.program.program_reading`); ``sim`` and ``n_steps``: its program's
    options and horizon (:meth:`swarm_jax.params.SimOptions.program`)."""
    def rerun(todo, sim):
        fn, _, bat = _chunk_program(model, sim, swept, devices, controller,
                                    scenarios.batching)
        block = len(devices) * scenarios.lanes
        size = math.ceil(len(todo) / block) * block
        vt = v[todo]
        vp = np.concatenate([vt, np.full(size - len(vt), vt[-1])])
        out, again = fn(base, pts, batch, *variant_indices(vp, n_s, bat), own, values, n_steps)
        for f in METRIC_NAMES:
            host[f][todo] = np.asarray(getattr(out, f))[: len(todo)]
        return np.asarray(again)[: len(todo)]

    try:  # the one policy simulate uses too (swarm_jax.neighbours.rerun_overflows)
        return N.rerun_overflows(overflow, sim, scenarios.batch.n_robots,
                                 scenarios.batch.n_obstacles, rerun)
    except N.CapacityError as e:
        raise StudyError(str(e)) from None
