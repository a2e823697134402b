"""The study and how to run it: its scenarios, its readings, what decides its id, the
execution options (which change no number), and the errors of a study."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np

from swarm_jax import scenarios as S
from swarm_jax.controller import PAPER, Controller
from swarm_jax.errors import SwarmJaxError
from swarm_jax.params import (
    ModelOptions,
    Params,
    SimOptions,
    limits_name,
    replace_flat,
)
from swarm_jax.rollout import lanes, layout
from swarm_jax.space import Space


class StudyError(SwarmJaxError):
    """A study that cannot run or be read: bad input, a directory that holds another study
    or is being written, damaged files (the message names the file), missing chunks."""


class PartialStudyWarning(UserWarning):
    """A table returned with ``allow_partial=True`` lacks chunks (the message says which)."""


@dataclass(frozen=True)
class ScenarioSet:
    """Scenarios of a study, padded into one batch, with their labels (each ``(S,)``)."""

    batch: S.Scenario
    name: np.ndarray
    family: np.ndarray
    seed: np.ndarray
    index: np.ndarray

    @property
    def size(self) -> int:
        return len(self.name)

    @property
    def batching(self) -> str:
        """The layout its scenes run in, from their shapes alone
        (:func:`swarm_jax.rollout.layout`): the one answer the study's id, the engine's chunk
        programs and padding, the reruns and the replay read."""
        return layout(self.batch.n_robots, self.batch.n_obstacles)

    @property
    def lanes(self) -> int:
        """The multiple its chunks are padded to per device under :attr:`batching`
        (:func:`swarm_jax.rollout.lanes`)."""
        return lanes(self.batching, self.batch.n_robots, self.batch.n_obstacles)


def scenario_set(parts: list[tuple[str, str, int, S.Scenario]]) -> ScenarioSet:
    """``parts``: ``(name, family, seed, batch)`` for each scenario family of the study."""
    batch = S.stack([b for *_, b in parts])
    lab = {k: [] for k in ("name", "family", "seed", "index")}
    for name, family, seed, b in parts:
        n = S.batch_size(b)
        lab["name"] += [name] * n
        lab["family"] += [family] * n
        lab["seed"] += [seed] * n
        lab["index"] += list(range(n))
    return ScenarioSet(batch, *(np.asarray(lab[k]) for k in ("name", "family", "seed", "index")))


@dataclass(frozen=True)
class Reading:
    """A model variant of a study: the static reading, and the parameters it sets on top of the
    study's base, as dotted names (``("gains.k_ov", 0.5)``, ``("sim.v_max", inf)``: they are
    its config's overrides, and its id's)."""

    name: str
    model: ModelOptions
    params: tuple[tuple[str, float], ...] = ()

    def base(self, base: Params) -> Params:
        """``base`` with this reading's parameters set (a :class:`Study` resolves it once per
        reading: :attr:`Study.reading_params`)."""
        return replace_flat(base, **dict(self.params))


@dataclass(frozen=True)
class Study:
    """Everything that decides a study's numbers (its id hashes this, nothing else)."""

    name: str
    space: Space
    base: Params
    scenarios: ScenarioSet
    readings: tuple[Reading, ...]
    sim: SimOptions
    definition: dict  # the resolved config that produced the above, for the id and manifest
    #: the control law every reading runs (:class:`swarm_jax.controller.Controller`, default
    #: the paper's) and its own params pytree (shared by every variant; not swept)
    controller: Controller = PAPER
    own: Any = None
    #: each reading's :class:`Params` (the base with the reading's parameters set), in the
    #: order of ``readings``: resolved once, here, and read by the config's validation, the
    #: engine (programs, table columns) and :meth:`limits`
    reading_params: tuple[Params, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "reading_params",  # frozen: set once, at construction
                           tuple(rd.base(self.base) for rd in self.readings))

    def params_of(self, reading: Reading) -> Params:
        """The :class:`Params` ``reading`` (one of :attr:`readings`) runs with."""
        return self.reading_params[self.readings.index(reading)]

    def limits(self, reading: Reading) -> str:
        """The named actuator limits a reading runs under (:func:`swarm_jax.params.limits_name`),
        or ``"swept"`` where ``sim.v_max`` / ``sim.u_max`` is an axis of the study."""
        if {"sim.v_max", "sim.u_max"} & {a.name for a in self.space.axes}:
            return "swept"
        sp = self.params_of(reading).sim
        return limits_name(sp.v_max, sp.u_max, self.sim.saturation)

    @property
    def study_id(self) -> str:
        d = self.definition
        if self.controller != PAPER:  # another law: other numbers, another id (the default's
            # ids are those of the studies run before the law was an argument)
            d = {**d, "controller": self.controller.name,
                 "controller_params": jax.tree_util.tree_map(np.asarray, self.own)}
        blob = json.dumps(d, sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


@dataclass(frozen=True)
class Execution:
    """How to run (changes no number): chunk size, shard, progress bar."""

    chunk_size: int = 2048
    shard_index: int = 0
    shard_count: int = 1
    progress: bool = True

    def __post_init__(self):
        if self.chunk_size < 1:
            raise StudyError(f"execution.chunk_size must be >= 1, got {self.chunk_size}")
        if self.shard_count < 1 or not 0 <= self.shard_index < self.shard_count:
            raise StudyError(f"shard.index must be in [0, shard.count), got index="
                             f"{self.shard_index}, count={self.shard_count}")


#: The most rows a study's table may have: at about :data:`ROW_BYTES` a row (some 60 columns
#: of 8 bytes, and pandas' copies), 2^27 rows are some 64 GiB in memory.
MAX_STUDY_ROWS = 2 ** 27
ROW_BYTES = 512


def study_size_problem(n_points: int, n_scenarios: int, n_readings: int) -> str | None:
    """Why a study of this shape is too large to hold (its table's estimated memory), or
    ``None``: checked from the numbers alone, before anything of that size is allocated."""
    rows = n_points * n_scenarios * n_readings
    if rows <= MAX_STUDY_ROWS:
        return None
    return (f"{n_points} points x {n_scenarios} scenarios x {n_readings} readings = {rows} "
            f"variants, whose table would take about {rows * ROW_BYTES / 2 ** 30:.3g} GiB, "
            f"above the {MAX_STUDY_ROWS} rows ({MAX_STUDY_ROWS * ROW_BYTES / 2 ** 30:.3g} GiB) "
            "a study may hold")
