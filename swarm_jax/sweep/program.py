"""The compiled chunk function of a reading: the variants' parameters and scenarios
gathered inside the program, sharded over the local devices, kept per process."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jax.sharding import PartitionSpec as P

from swarm_jax import names
from swarm_jax import neighbours as N
from swarm_jax import scenarios as S
from swarm_jax.controller import PAPER, Controller
from swarm_jax.params import (
    ModelOptions,
    Params,
    SimOptions,
    SwitchValues,
    replace_flat,
)
from swarm_jax.rollout import jit, make_rollout
from swarm_jax.sweep.study import StudyError


def make_chunk_fn(model: ModelOptions, sim: SimOptions, swept: tuple[str, ...],
                  controller: Controller = PAPER, batching: str = "auto") -> Callable:
    """``f(base, points, scenarios, p_idx, s_idx, own=None, values=None, n_steps=None) ->
    Metrics (C,)``: gathers each variant's parameters and scenario inside the compiled program,
    then rolls the chunk out under ``controller`` (``own``: its params). ``values``: the
    reading's value switches as data (:class:`~swarm_jax.params.SwitchValues`, for a ``model``
    that is a :meth:`~swarm_jax.params.ModelOptions.program`); ``None``: ``model``'s own,
    static. ``n_steps``: the horizon as data (:meth:`~swarm_jax.params.SimOptions.horizon`,
    for a ``sim`` that is a :meth:`~swarm_jax.params.SimOptions.program`); ``None``:
    ``sim.n_steps``, static.

    On the neighbour path (``sim.neighbours == "cells"``, with ``sim.capacities``) it returns
    ``(Metrics (C,), overflow (C,))``: the variants flagged in ``overflow`` outgrew the
    capacities and are rerun by the engine (:func:`_rerun_overflows`).

    ``batching`` as :func:`swarm_jax.make_rollout` takes it (``auto``: by the scene's shapes,
    the rule :func:`swarm_jax.simulate` and a replay follow too)."""
    cells = sim.neighbours == "cells"
    make_rollout(model, sim, batching, controller=controller)  # refuses bad options here

    def chunk(base: Params, points: dict, scn: S.Scenario, p_idx, s_idx, own=None,
              values: SwitchValues | None = None, n_steps=None):
        over = {k: points[k][p_idx] for k in swept}
        params = replace_flat(base, **over) if over else base
        reading = model if values is None else model.traced(values)
        rollout = make_rollout(reading, sim, batching, controller=controller)
        out = rollout(params, jax.tree_util.tree_map(lambda x: x[s_idx], scn), own, n_steps)
        return (out.metrics, out.overflow) if cells else out.metrics

    return chunk


def program_reading(model: ModelOptions, controller: Controller = PAPER
                    ) -> tuple[ModelOptions, SwitchValues | None]:
    """``(program, values)``: the reading that names ``model``'s compiled program in a study,
    and the value switches that program takes as data. Under a law that reads its value
    switches as numbers (``controller.value_switches``, the paper's) they are
    ``model.program()`` and ``model.values()`` (:class:`~swarm_jax.params.ModelOptions`):
    the readings that differ in value switches alone share a program. Under any other law,
    ``(model, None)``: one program per reading."""
    if controller.value_switches:
        return model.program(), model.values()
    return model, None


@functools.lru_cache(maxsize=8)
def _chunk_program(model: ModelOptions, sim: SimOptions, swept: tuple[str, ...],
                   devices: tuple, controller: Controller = PAPER, batching: str = "minor_axis"
                   ) -> tuple[Callable, NamedSharding, NamedSharding]:
    """The jitted chunk function of a program's reading (:func:`program_reading`) and options
    (``sim``: a :meth:`~swarm_jax.params.SimOptions.program`, the horizon then data), and its
    (replicated, batch) shardings: ``fn(base, points, scenarios, p_idx, s_idx, own, values,
    n_steps)``. ``batching``: the layout decided for the study's scenes
    (:func:`swarm_jax.rollout.layout`). On several devices each device runs its share of the
    chunk as its own program (``shard_map``): under ``per_variant`` the loop a single run
    compiles; on the lanes, a loop whose data-dependent trip counts (the connectivity metric's
    label rounds, the neighbour lists' rebuilds) are its own share's. XLA's partitioning of
    the whole chunk gave the same bits but met at every such trip (an all-reduce of the
    loop's condition across the devices): the default study's chunk ran 1.24-1.35x slower so
    on two CPU devices (``python -m benchmarks.chunk_partitioning -- sim.n_steps=4000``).

    Kept per process, so that a second run of the same shapes (a resume, another shard, a
    notebook rerun) reuses the compiled program instead of compiling again.
    """
    mesh = Mesh(np.asarray(devices), ("v",))
    rep, bat = NamedSharding(mesh, PartitionSpec()), NamedSharding(mesh, PartitionSpec("v"))
    chunk = make_chunk_fn(model, sim, swept, controller, batching)
    if len(devices) > 1:
        chunk = jax.shard_map(chunk, mesh=mesh, in_specs=(P(), P(), P(), P("v"), P("v"), P(),
                                                          P(), P()),
                              out_specs=P("v"), check_vma=False)
    fn = jit(chunk, in_shardings=(rep, rep, rep, bat, bat, rep, rep, rep), out_shardings=bat)
    return fn, rep, bat


def variant_indices(v: np.ndarray, n_s: int, sharding: NamedSharding) -> tuple:
    """``(p_idx, s_idx)`` of variants ``v`` (variant ``point * n_s + scenario``) as a chunk
    program takes them: int32, on the batch ``sharding``, put there from the host as they
    are."""
    return (jax.device_put(np.asarray(v // n_s, np.int32), sharding),
            jax.device_put(np.asarray(v % n_s, np.int32), sharding))


#: The fewest rows of a padded points table or scenario batch (:func:`table_rows`): a
#: small table costs nothing in the program, and every study of up to 64 points (or
#: scenarios) shares one shape.
TABLE_ROWS = 64


def table_rows(n: int) -> int:
    """The rows a study's points table or scenario batch (``n`` rows) is padded to in its chunk
    programs: :data:`TABLE_ROWS` up to that many, then the next power of two. Studies whose
    tables differ only in their number of rows within one size (a finer grid, another design
    of the same factors, a few more scenarios) pass arrays of one shape, so they compile one
    program and the next reads it from the compilation cache. The rows past ``n`` repeat the
    last one; the variants' indices never reach them, so no variant's numbers change."""
    return max(TABLE_ROWS, 1 << (max(n, 1) - 1).bit_length())


def padded_tables(points: dict, batch: S.Scenario) -> tuple[dict, S.Scenario]:
    """``points`` (``{name: (P,)}``) and the scenario ``batch`` (leaves ``(S, ...)``) with
    their leading axes padded to :func:`table_rows` by repeating the last row: what a chunk
    program takes (:func:`make_chunk_fn` gathers from both by the variants' indices)."""
    def pad(x):
        x = np.asarray(x)
        extra = table_rows(x.shape[0]) - x.shape[0]
        return np.concatenate([x, np.repeat(x[-1:], extra, axis=0)]) if extra else x

    return ({k: S.on_device(pad(v)) for k, v in points.items()},
            jax.tree_util.tree_map(lambda x: S.on_device(pad(x)), batch))


def _neighbour_sim(sim: SimOptions, scn: S.Scenario, base: Params, pts: dict) -> SimOptions:
    """``sim`` with the path decided and, for the neighbour path, the capacities sized from
    the whole scenario set and the largest swept ranges (:func:`swarm_jax.neighbours.resolve`).
    Capacities change no number while nothing overflows, so neither the chunk nor the shard
    a variant lands in changes its bits. Radii for which the lists would miss a contact are
    refused first (:func:`swarm_jax.neighbours.check_params`)."""
    if N.mode(sim, scn.n_robots, scn.n_obstacles) == "dense":
        return N.resolve(sim, scn, base)
    over = {k: v for k, v in pts.items() if names.group(k) in ("gains", "metric")}
    sized = replace_flat(base, **over) if over else base
    try:
        N.check_params(sized)
    except ValueError as e:
        raise StudyError(str(e)) from None
    return N.resolve(dataclasses.replace(sim, neighbours="cells"), scn, sized)
