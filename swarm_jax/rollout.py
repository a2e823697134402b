"""Rollouts: ``lax.scan`` over the swarm step, metrics reduced in the carry.

``make_rollout(model, sim)`` closes over the static options and returns a pure function
``rollout(params, scenario, own=None, n_steps=None) -> Rollout`` (metrics, trajectory or
``None``, overflow bits or ``None``); jit it (or use :func:`simulate`). ``n_steps`` gives the
horizon as data: :func:`simulate` and the sweep's chunks pass it so, and runs that differ in
their horizon alone share one compiled program.

The scan is written as named pieces: ``_scan`` scans ``n_steps / metric_every`` blocks
(``_block``: the steps, then the finiteness check and the slow metrics), each a scan of
steps (``_step``), carrying :class:`Blocks` and :class:`Steps`. Every pair sum of a step
and of the metrics goes through the pair path (:mod:`swarm_jax.paths`: dense, or the
neighbour lists), the code ``swarm_jax.step`` runs too.

Inputs are batch-major as a user holds them: a batch of scenarios from ``vmap`` over keys has
leaves ``(V, n)``; params leaves are scalars or ``(V,)``; a single scenario broadcasts against a
batch of params (and the other way round). Inside, the batch moves to the minor axis once,
before the scan, and the step runs on robots-first arrays (:mod:`swarm_jax.controller`).

**Layouts.** ``batching="auto"`` (the default) chooses by the scene's shapes alone
(:func:`layout`, never the batch, so that a sweep's row and its replay, a chunk and a single
run take the same one): the lane layout ``minor_axis`` for small scenes such as the paper's,
``per_variant`` from :data:`LAYOUT_PAIRS` dense pairs up.

**Lane padding.** On the lane layout the batch is padded to a multiple of :data:`LANES` variants
(repeating the last one) and laid out ``(n, 1, V)``; :func:`simulate` pads before the compiled
program, on the host (:func:`pad_to_lanes`, and :func:`unpad` after it: copies of values, no
program of their own), so every batch of as many blocks (a single run, 23 variants, 64) runs
one program, compiled once.
Measured, a variant's results are then the same bits in a batch of 1, of 17 or of 4096, at any
position and on one or two devices (``tests/test_rollout.py``);
unpadded, XLA:CPU compiled a short or ragged batch to other vector code (other fused
multiply-adds) and a variant's last bits depended on the size of its batch. The unit axis is
for speed: ``(n, 1, V)`` runs about 15 % faster than ``(n, V)`` on this project's CPU
(``python -m benchmarks.ab``). But a single run then costs what 64 do, which at large ``N``
is seconds: ``batching="per_variant"`` runs the single-swarm rollout one variant at a time
(``lax.map`` over the flattened batch: robots, obstacles and pairs on the vector lanes,
nothing padded). Its loop body is one program whatever the batch's size, so a variant's bits
do not depend on the batch there either, a loop of one trip included
(``tests/test_layout.py``); it equals the lane layout to a tolerance, not bitwise. A full
batch of 64 still costs less per variant on the lanes (measured: 1.25x less at 256 robots
among 941 obstacles, 1.1-3x from the threshold up, 7x at 16 among 64, where the lanes are kept), but
a single run of a large scene is 25x faster one variant at a time
(``python -m benchmarks.single_run``). ``batching="vmap"`` instead maps
``jax.vmap`` over the single-swarm rollout: the textbook layout, kept as the reference (equal
to a tolerance, not bitwise) and for the benchmarks.
"""

# (no postponed annotations: the NamedTuples' field types must be real objects for the API
# reference, which reads them from each tuple's generated __new__)

import contextlib
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, partial
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from swarm_jax import metrics as M
from swarm_jax import neighbours as N
from swarm_jax.compilation_cache import use_default as use_default_compilation_cache
from swarm_jax.controller import PAPER, Controller, Kinematics, World
from swarm_jax.errors import SwarmJaxError, check_type
from swarm_jax.params import DEFAULT_MODEL, ModelOptions, Params, SimOptions, as_arrays
from swarm_jax.params import validate_params as _validate
from swarm_jax.paths import Dense, Lists, pair_path, world_at
from swarm_jax.scenarios import Scenario, validate_scenario
from swarm_jax.swarm import minor, world

#: The batch is padded to a multiple of this many variants (four times the 16 float32 lanes of
#: AVX-512). The sweep engine sizes its chunks in multiples of it per device.
LANES = 64


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Trajectory:
    """Decimated record, batch-major: ``t (*B, T)``; ``px, py, vx, vy (*B, T, n)``.

    Sample ``j`` is the state after ``(j + 1) * record_every`` steps.
    """

    t: jax.Array
    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array


def batch_shape(params: Params, scn: Scenario) -> tuple[int, ...]:
    """The common batch shape of a params pytree and a scenario (batch-major), or a
    ``ValueError`` naming both shapes."""
    scn_batch = scn.robot_x.shape[:-1]
    shapes = [np.shape(x) for x in jax.tree_util.tree_leaves(params)]
    try:
        param_batch = np.broadcast_shapes(*shapes) if shapes else ()
        return tuple(np.broadcast_shapes(param_batch, scn_batch))
    except ValueError:
        bad = sorted({s for s in shapes if s})
        raise ValueError(f"params of batch shape(s) {bad} do not broadcast with a scenario "
                         f"batch of shape {scn_batch}: give params leaves of shape "
                         f"{scn_batch} or scalars, or a single scenario") from None


def _to_lanes(x: jax.Array, own: int, v: int, v_pad: int) -> jax.Array:
    """``(*B, *own)`` -> ``(1, v_pad, *own)``, padding by repeating the last variant."""
    x = x.reshape((v,) + x.shape[x.ndim - own:])
    if v_pad > v:
        x = jnp.concatenate([x, jnp.repeat(x[-1:], v_pad - v, 0)], 0)
    return x[None]


def _from_lanes(x: jax.Array, batch: tuple[int, ...], v: int) -> jax.Array:
    """``(1, v_pad, *rest)`` -> ``(*B, *rest)``."""
    return x[0, :v].reshape(batch + x.shape[2:])


class Rollout(NamedTuple):
    """What a rollout returns, batch-major: the :class:`~swarm_jax.metrics.Metrics` (each
    ``(*B)``), the :class:`Trajectory` (``None`` unless ``sim.record_every``) and, on the
    neighbour path, ``overflow`` ``(*B)`` int32, the bits of
    :data:`swarm_jax.neighbours.OVERFLOW` of every variant whose lists outgrew
    ``sim.capacities`` (those variants' results are not to be used: rerun them,
    :func:`swarm_jax.neighbours.rerun_overflows`); ``None`` on the dense path."""

    metrics: M.Metrics
    trajectory: Trajectory | None
    overflow: jax.Array | None


class Steps(NamedTuple):
    """What the steps of a block carry (robots-first): the state ``k``, the state before it,
    the accumulators, the sample of the step before (``pending``, folded in one step late) and
    what the pair path carries (``near``: ``None`` on the dense path)."""

    k: Kinematics
    prev: Kinematics
    ms: M.MetricState
    pending: M.StepSample
    near: N.Near | None


class Blocks(NamedTuple):
    """What the blocks carry: the steps' carry and the sample of the block's last step
    (``last``, for the flush after the last block). Its fields lie in this order, ``near``
    last, so that the scan's carried buffers are in the order they always had."""

    k: Kinematics
    prev: Kinematics
    ms: M.MetricState
    pending: M.StepSample
    last: M.StepSample
    near: N.Near | None

    def steps(self) -> Steps:
        return Steps(self.k, self.prev, self.ms, self.pending, self.near)


class _Scan(NamedTuple):
    """What every step and block of one rollout reads: the pair path (:mod:`swarm_jax.paths`,
    holding the params and the world at ``t = 0``), the params, that world, the state's dtype
    and whether the trajectory is recorded."""

    path: Dense | Lists
    p: Params
    w0: World
    dtype: object
    record: bool
    progress: bool = False


#: The host functions the rollout's progress callback reports to, innermost last
#: (:func:`reporting`); the program only carries the callback when asked for it.
_PROGRESS: list[Callable[[int], None]] = []


def _tick(steps, ok) -> None:
    """The callback of a rollout with progress: ``steps`` done (``ok``: the block's finiteness
    check, passed so that the callback runs after the block's steps)."""
    if _PROGRESS:
        _PROGRESS[-1](int(steps))


@contextlib.contextmanager
def reporting(fn: Callable[[int], None] | None):
    """``with reporting(fn):`` the progress of the rollouts run inside (programs made with
    ``make_rollout(..., progress=True)``) goes to ``fn(steps)`` (``None``: nowhere)."""
    if fn is None:
        yield
        return
    _PROGRESS.append(fn)
    try:
        yield
    finally:
        _PROGRESS.remove(fn)


def _step(s: _Scan, c: Steps, i) -> tuple[Steps, None]:
    """One step: fold in the previous step's sample, sample this one, advance the state."""
    # The fast metrics read only the carry: the state k, the state before it, and the sample
    # of the step before (accumulated now, one step late, so that it is a buffer and not an
    # expression XLA:CPU would re-derive in every accumulator). Reading the new state instead
    # would re-derive the control law inside the metrics' kernels (docs/architecture.md).
    ms = M.accumulate(c.ms, c.pending, s.p)
    t = i.astype(s.dtype) * s.p.sim.dt
    # the lists are made complete for k first: the sample and the step both read them (on
    # the dense path nothing is traced here)
    near = s.path.refresh(c.near, c.k, t)
    pending = s.path.sample(c.prev, c.k, world_at(s.w0, t), near, t)
    k_new, near = s.path.advance(c.k, i, t, near)
    return Steps(k_new, c.k, ms, pending, near), None


def _block(s: _Scan, c: Blocks, idx) -> tuple[Blocks, Kinematics | None]:
    """``metric_every`` steps (``idx``: their indices), then the finiteness check and the slow
    metrics; the block's final state is recorded (when the trajectory is)."""
    k_start = c.k
    (k, prev, ms, pending, near), _ = lax.scan(partial(_step, s), c.steps(), idx)
    ok = jnp.all((jnp.isfinite(k.p) & jnp.isfinite(k.v)) | ~s.w0.rmask, axis=0)
    # a diverged variant is frozen at its last finite state and flagged; its batch
    # neighbours are untouched (everything is element-wise in the batch)
    if s.progress:  # the steps done, to the host; reads nothing the metrics or the state use
        jax.debug.callback(_tick, idx[-1] + 1, ok)
    k = Kinematics(*(jnp.where(ok, a, b) for a, b in zip(k, k_start, strict=True)))
    prev = Kinematics(*(jnp.where(ok, a, b) for a, b in zip(prev, k_start, strict=True)))
    ms = ms._replace(nonfinite=ms.nonfinite | ~ok)
    t = (idx[-1] + 1).astype(s.dtype) * s.p.sim.dt
    w_t = world_at(s.w0, t)
    # the sample of the block's last step, carried (so written once) for the flush after the
    # last block; the next block samples that step again in its own turn
    near = s.path.refresh(near, k, t)
    last = s.path.sample(prev, k, w_t, near, t)
    ms = s.path.slow(ms, k, w_t, t, near)
    return Blocks(k, prev, ms, pending, last, near), (k if s.record else None)


def _trajectory(rec: Kinematics, sim: SimOptions, p: Params, dtype) -> Trajectory:
    """The recorded block ends ``(n_blocks, n, *B)`` -> every ``record_every``-th step,
    batch-major."""
    q = sim.record_every // sim.metric_every
    rec = jax.tree_util.tree_map(lambda a: a[q - 1::q], rec)  # (T, n, *B)
    t_rec = jnp.arange(1, rec.p.shape[0] + 1).astype(dtype) * sim.record_every
    back = lambda a: jnp.moveaxis(a, (0, 1), (-2, -1))  # -> (*B, T, n)  # noqa: E731
    return Trajectory(t=p.sim.dt[..., None] * t_rec, px=back(rec.p.real),
                      py=back(rec.p.imag), vx=back(rec.v.real), vy=back(rec.v.imag))


def _scan(model: ModelOptions, sim: SimOptions, controller: Controller, p: Params,
          scn: Scenario, own, progress: bool = False, n_steps=None) -> Rollout:
    """The rollout on scenario leaves ``(*B, n)`` and params leaves ``(*B)``, any ``B``: the
    state moved robots-first, ``n_steps / metric_every`` blocks scanned, the metrics
    finalised. ``progress``: report the steps done after every block (:func:`reporting`).
    ``n_steps``: the horizon as data (an integer scalar, traced or not) in place of
    ``sim.n_steps``: the blocks run in a loop of that many trips (no trajectory then)."""
    dtype = scn.robot_x.dtype
    # positions and velocities packed as complex numbers: one output array per planar
    # vector, so that XLA:CPU computes each field once (swarm_jax.controller)
    p0 = lax.complex(minor(scn.robot_x), minor(scn.robot_y))
    k0 = Kinematics(p0, jnp.zeros_like(p0))
    w0 = world(scn)
    path = pair_path(model, sim, p, w0, controller, own)
    s = _Scan(path, p, w0, dtype, bool(sim.record_every), progress)
    every = sim.metric_every
    none = M.no_sample(k0.p.shape[1:], dtype)
    ms0 = path.init_metrics(k0, w0)
    carry0 = Blocks(k0, k0, ms0, none, none, path.init(k0))
    if n_steps is None:  # the horizon in the program: a scan over the blocks' step indices
        blocks = jnp.arange(sim.n_steps).reshape(sim.n_steps // every, every)
        end, rec = lax.scan(partial(_block, s), carry0, blocks)
        n_steps, n_blocks = sim.n_steps, sim.n_steps // every
    else:  # the horizon as data: the same block, its indices made from the trip's number
        first = jnp.arange(every)  # the index dtype the scan's arange has
        n_blocks = (jnp.asarray(n_steps) // every).astype(first.dtype)
        end = lax.fori_loop(jnp.zeros((), first.dtype), n_blocks,
                            lambda b, c: _block(s, c, b * every + first)[0], carry0)
    w_end = world_at(w0, jnp.asarray(n_steps, dtype) * p.sim.dt)
    ms = M.accumulate(M.accumulate(end.ms, end.pending, p), end.last, p)  # the last two steps
    metrics = M.finalize(ms, end.k, w_end, p, n_blocks, scn.is_trap)
    traj = _trajectory(rec, sim, p, dtype) if sim.record_every else None
    return Rollout(metrics, traj, path.overflow(end.near))


def _broadcast(params: Params, scn: Scenario) -> tuple[Params, Scenario, tuple[int, ...]]:
    """Params and scenario broadcast to their common batch ``B`` (params in the scenario's
    dtype): ``(params (*B), scenario (*B, ...), B)``."""
    batch = batch_shape(params, scn)
    dtype = scn.robot_x.dtype
    scn_nd = scn.robot_x.ndim - 1  # the scenario's own batch rank
    scn = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, batch + x.shape[scn_nd:]), scn)
    p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(jnp.asarray(x, dtype), batch),
                               params)
    return p, scn, batch


def _minor_axis(model, sim, controller, params: Params, scn: Scenario, own,
                progress: bool = False, n_steps=None) -> Rollout:
    """The batch flattened, padded to whole blocks of :data:`LANES` and laid ``(n, 1, V)``
    (the module's docstring says why), rolled out, and brought back to ``B``."""
    p, scn, batch = _broadcast(params, scn)
    v = math.prod(batch)
    v_pad = -(-v // LANES) * LANES
    p = jax.tree_util.tree_map(lambda x: _to_lanes(x, 0, v, v_pad), p)
    scn = jax.tree_util.tree_map(lambda x: _to_lanes(x, x.ndim - len(batch), v, v_pad), scn)
    out = _scan(model, sim, controller, p, scn, own, progress, n_steps)
    return jax.tree_util.tree_map(lambda x: _from_lanes(x, batch, v), out)


def _vmap(model, sim, controller, params: Params, scn: Scenario, own,
          n_steps=None) -> Rollout:
    """``jax.vmap`` of the single-swarm rollout over the flattened batch (the reference)."""
    p, scn, batch = _broadcast(params, scn)
    v = math.prod(batch)
    flat = lambda x: x.reshape((v,) + x.shape[len(batch):])  # noqa: E731
    out = jax.vmap(partial(_scan, model, sim, controller, n_steps=n_steps),
                   in_axes=(0, 0, None))(*jax.tree_util.tree_map(flat, (p, scn)), own)
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), out)


def _per_variant(model, sim, controller, params: Params, scn: Scenario, own,
                 progress: bool = False, n_steps=None) -> Rollout:
    """``lax.map`` of the single-swarm rollout over the flattened batch: one variant at a
    time, robots (and obstacles, pairs) on the vector lanes (``progress``: each variant
    reports its own steps, one after the other)."""
    p, scn, batch = _broadcast(params, scn)
    v = math.prod(batch)
    flat = lambda x: x.reshape((v,) + x.shape[len(batch):])  # noqa: E731
    one = lambda ps: _scan(model, sim, controller, ps[0], ps[1], own, progress,  # noqa: E731
                           n_steps)
    out = lax.map(one, jax.tree_util.tree_map(flat, (p, scn)))
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), out)


BATCHINGS = {"minor_axis": _minor_axis, "vmap": _vmap, "per_variant": _per_variant}

#: ``batching`` values: ``auto`` decided by the scene's shapes (:func:`layout`).
BATCHING_CHOICES = ("auto", *BATCHINGS)

#: Scenes of at least this many dense pairs ``n (m + n)`` run one variant at a time
#: (``per_variant``) under ``batching="auto"``. Measured (``python -m benchmarks.single_run``,
#: ``docs/benchmarks.md``): in a full batch of 64, one variant at a time costs 3.1x the lanes'
#: per variant at 64 robots among 192 obstacles (16 384 pairs), 1.08x at 128 among 512
#: (81 920) and 1.25x at 256 among 941, while a single run is 22-25x faster from 128 among
#: 512; so the threshold lies between, at 2^16, and mid-size studies keep the lanes. It is
#: above the neighbour path's :data:`swarm_jax.neighbours.AUTO_PAIRS`, so every scene ``auto``
#: runs dense keeps the lane layout and its programs (and every study of such scenes its id).
LAYOUT_PAIRS = 65_536


def layout(n_robots: int, n_obstacles: int) -> str:
    """The batching ``auto`` takes for a scene of these shapes: ``per_variant`` (robots on the
    vector lanes) from :data:`LAYOUT_PAIRS` dense pairs up, else ``minor_axis`` (variants on
    them). A function of the scene alone, never of the batch: a sweep's row and its replay,
    a chunk and a single run of the same scene take the same layout."""
    return "per_variant" if n_robots * (n_obstacles + n_robots) >= LAYOUT_PAIRS else "minor_axis"


def check_batching(batching) -> None:
    """Refuse a ``batching`` that is none of :data:`BATCHING_CHOICES`, naming it."""
    if not isinstance(batching, str) or batching not in BATCHING_CHOICES:
        raise SwarmJaxError(f"batching must be one of {', '.join(map(repr, BATCHING_CHOICES))}, "
                            f"got {batching!r}")


def resolve_batching(batching: str, n_robots: int, n_obstacles: int) -> str:
    """``batching`` with ``auto`` decided by the scene's shapes (:func:`layout`)."""
    check_batching(batching)
    return layout(n_robots, n_obstacles) if batching == "auto" else batching


def lanes(batching: str, n_robots: int, n_obstacles: int) -> int:
    """The multiple a batch is padded to under this batching and scene: :data:`LANES` on the
    lane layout (``minor_axis``), 1 otherwise (nothing to pad, each variant runs alone)."""
    return LANES if resolve_batching(batching, n_robots, n_obstacles) == "minor_axis" else 1


def make_rollout(model: ModelOptions, sim: SimOptions,
                 batching: Literal["auto", "minor_axis", "per_variant", "vmap"] = "auto",
                 controller: Controller = PAPER, progress: bool = False) -> Callable:
    """Factory of the pure rollout function for the given static options and control law
    (:class:`swarm_jax.controller.Controller`, default the paper's):
    ``rollout(params, scenario, own=None, n_steps=None) -> Rollout`` (``own``: the
    controller's own params pytree, shared by the batch). Jit it (or use :func:`simulate`).

    ``n_steps``: the horizon as data (an integer scalar, in place of ``sim.n_steps``; with
    ``sim.record_every == 0``): one compiled program then runs every horizon, with the bits
    a program compiled for each one gives (:meth:`swarm_jax.params.SimOptions.program`).
    Reverse-mode ``jax.grad`` needs the horizon in ``sim`` (a loop of traced length has no
    reverse mode); forward mode works either way.

    ``batching``: ``minor_axis`` (variants on the vector lanes, ``(n, 1, V)``),
    ``per_variant`` (a ``lax.map`` of the single-swarm rollout: robots on the lanes), ``vmap``
    (the reference) or ``auto`` (by the scene's shapes when called, :func:`layout`).

    The path is taken as given (:mod:`swarm_jax.paths`): ``sim.neighbours="cells"`` (the
    neighbour lists) needs ``sim.capacities`` and reports ``Rollout.overflow``; ``auto`` needs
    concrete inputs to be decided and sized, which the drivers do (:func:`simulate`, the
    sweep engine, both through :func:`swarm_jax.neighbours.resolve`), so here it runs the
    dense path.

    ``progress``: after every block of ``sim.metric_every`` steps the program calls back to
    the host with the steps done (:func:`simulate`'s ``progress``; ``minor_axis`` and
    ``per_variant``). The callback reads nothing the step computes with: the numbers are the
    same bits.
    """
    check_arguments(model=model, sim=sim)
    check_batching(batching)
    if progress and batching == "vmap":
        raise SwarmJaxError("progress is reported by the minor_axis and per_variant batchings "
                            "only")
    if not progress:  # the rollout as it always was
        return partial(_rollout, batching, model, sim, controller)
    return partial(_rollout, batching, model, sim, controller, progress=True)


def _rollout(batching: str, model, sim, controller, params: Params, scn: Scenario,
             own=None, n_steps=None, progress: bool = False) -> Rollout:
    batching = resolve_batching(batching, scn.n_robots, scn.n_obstacles)
    extra = {"progress": True} if progress else {}  # none: the call it always was
    if n_steps is not None:
        check_horizon(sim, n_steps)
        extra["n_steps"] = n_steps
    return BATCHINGS[batching](model, sim, controller, params, scn, own, **extra)


def check_horizon(sim: SimOptions, n_steps) -> None:
    """Refuse a horizon given as data (``rollout(..., n_steps=)``) that the program cannot take:
    with a trajectory recorded (its length is a shape: give the horizon in ``sim``), or a
    concrete one that is not a positive multiple of ``sim.metric_every``."""
    if sim.record_every:
        raise SwarmJaxError(f"n_steps as data needs sim.record_every == 0 (a recorded "
                            f"trajectory's length is a shape), got record_every="
                            f"{sim.record_every}: give the horizon in sim.n_steps")
    if isinstance(n_steps, jax.core.Tracer):
        return
    a = np.asarray(n_steps)
    if (a.shape != () or a.dtype.kind not in "iu" or int(a) < 1
            or int(a) % sim.metric_every):
        raise SwarmJaxError(f"n_steps must be a positive integer multiple of sim.metric_every "
                            f"({sim.metric_every}), got {n_steps!r}")


#: XLA compiler options for the programs that run the rollout, by backend (:func:`jit`).
#: On CPU: 512-bit vectors (the step is a few large fused loops, bound by arithmetic, and
#: AVX-512 runs them 1.4-1.8x faster, ``docs/benchmarks.md``; the width is a preference, CPUs
#: without AVX-512 keep their widest vectors), and no YNNPACK library fusions: above a batch
#: size XLA:CPU hands reductions, with the square roots around them, to library kernels that
#: round differently from its own code, so a variant's bits depended on its batch. The step
#: has no such reduction left in its loop (:mod:`swarm_jax.pairwise`); the option keeps any
#: other one in XLA's own code (measured: no cost, ``python -m benchmarks.ab``).
COMPILER_OPTIONS: dict[str, dict] = {
    "cpu": {"xla_cpu_prefer_vector_width": 512, "xla_cpu_experimental_ynn_fusion_type": ""},
}


def jit(fn: Callable, **kwargs) -> Callable:
    """``jax.jit(fn, **kwargs)`` with :data:`COMPILER_OPTIONS` for the default backend.

    Call it when the program is built, not at import: it asks JAX for the backend.
    """
    return jax.jit(fn, compiler_options=COMPILER_OPTIONS.get(jax.default_backend()), **kwargs)


@cache
def _simulate_fn(top_level: bool = True) -> Callable:
    """The jitted rollout behind :func:`simulate`: with :data:`COMPILER_OPTIONS` when it is the
    top-level program (``top_level``), a plain ``jax.jit`` inside another transformation (JAX
    takes compiler options on the outermost jit only; there the caller's jit decides them)."""
    def run(params, scn, own, n_steps, model, sim, batching, controller, progress=False):
        # a plain tuple out of the program, (metrics, trajectory) or with the overflow bits:
        # the program's results are named by their place in it (jax.result_info, part of the
        # program's text), as they always were
        rollout = make_rollout(model, sim, batching, controller, progress)
        return tuple(rollout(params, scn, own, n_steps))

    names = ("model", "sim", "batching", "controller", "progress")
    return jit(run, static_argnames=names) if top_level else jax.jit(run, static_argnames=names)


def pad_to_lanes(params: Params, scn: Scenario, v_pad: int) -> tuple[Params, Scenario]:
    """The batch of ``params`` and ``scn`` flattened and padded to ``v_pad`` variants (repeating
    the last), batch-major ``(v_pad, *own)``: what the lane layout's program takes. On the
    host, in NumPy: a copy of values, no compiled program (a small jitted one per shape cost
    every process a trace, a lowering and a cache read). Params cast to the scenario's dtype
    (NumPy rounds as XLA does). Inputs committed to one device are padded onto it; others
    (host data, arrays JAX placed by default, arrays across devices) go to the default
    device."""
    batch = batch_shape(params, scn)
    v = math.prod(batch)
    scn_nd = scn.robot_x.ndim - 1

    def flat(x, own):
        tail = x.shape[x.ndim - own:]
        x = np.broadcast_to(x, batch + tail).reshape((v,) + tail)
        return np.concatenate([x, np.repeat(x[-1:], v_pad - v, 0)], 0) if v_pad > v else x

    dtype = scn.robot_x.dtype
    padded = (jax.tree_util.tree_map(lambda x: flat(np.asarray(x, dtype), 0), params),
              jax.tree_util.tree_map(lambda x: flat(np.asarray(x), np.ndim(x) - scn_nd), scn))
    # inputs a caller placed on one device (committed there) run there, as before
    placed = {d for x in jax.tree_util.tree_leaves((params, scn))
              if isinstance(x, jax.Array) and x.committed for d in x.devices()}
    return jax.device_put(padded, placed.pop()) if len(placed) == 1 else padded


def unpad(out, batch: tuple[int, ...]):
    """The first ``prod(batch)`` variants of a padded, batch-major result (leaves
    ``(v_pad, ...)``), reshaped to ``batch``: JAX arrays, sliced on the host (no compiled
    program); a result of whole lane blocks in a flat batch is returned as it is."""
    v = math.prod(batch)

    def one(x):
        if x.shape[0] == v and len(batch) == 1:
            return x
        # on the device the program ran on, where its inputs were committed
        return jax.device_put(np.asarray(x)[:v].reshape(batch + x.shape[1:]),
                              x.sharding if x.committed else None)

    return jax.tree_util.tree_map(one, out)


def _run(params, scn, own, model, sim, batching, controller=PAPER, top: bool = True,
         progress: bool = False):
    """The compiled rollout; on the lane layout (``minor_axis``) the batch padded to whole
    blocks of :data:`LANES` outside the program: every batch of as many blocks (a single run,
    17 variants, 64) runs one program, compiled once. The program pads nothing itself then
    (its batch is whole blocks), so each variant gets the bits it gets in any batch.
    ``per_variant`` pads nothing (each variant runs alone, through the same loop body). Inside
    a transformation (``top`` false) the rollout is called as it is (under ``vmap`` the batch
    seen here is not the real one, and padding it would multiply the work).

    At the top level the horizon is data (:meth:`~swarm_jax.params.SimOptions.program`): runs
    that differ in ``sim.n_steps`` alone run one program. Inside a transformation it stays in
    the program, so that ``jax.grad`` (reverse mode) applies."""
    fn = _simulate_fn(top)
    batching = resolve_batching(batching, scn.n_robots, scn.n_obstacles)
    extra = {"progress": True} if progress else {}  # none: the call it always was
    steps, sim = (sim.horizon(), sim.program()) if top else (None, sim)
    if batching != "minor_axis" or not top:
        return Rollout(*fn(params, scn, own, steps, model, sim, batching, controller, **extra))
    batch = batch_shape(params, scn)
    v_pad = -(-math.prod(batch) // LANES) * LANES
    out = fn(*pad_to_lanes(params, scn, v_pad), own, steps, model, sim, batching, controller,
             **extra)
    return Rollout(*unpad(out, batch))


def _concrete(tree) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


def _top_level(tree) -> bool:
    """Is this call outside every JAX transformation (no traced input, no trace under way)?
    The trace state also catches a ``jax.jit`` of a closure whose inputs are all concrete."""
    from jax._src import core  # trace_state_clean is not exported by jax.core

    clean = getattr(core, "trace_state_clean", lambda: True)
    return _concrete(tree) and clean()


def check_arguments(params=None, scn=None, model=None, sim=None) -> None:
    """Refuse an argument of the wrong kind (a string where a ``Scenario`` or a
    ``ModelOptions`` belongs), naming it; ``None`` skips one."""
    hint = " (from_points, make_scenario, paper_u_trap, ...)"
    for name, value, cls, h in (("params", params, Params, ""), ("scenario", scn, Scenario, hint),
                                ("model", model, ModelOptions, ""),
                                ("sim", sim, SimOptions, "")):
        if value is not None:
            check_type(name, value, cls, h)


def simulate(params: Params, scn: Scenario, model: ModelOptions | None = None,
             sim: SimOptions | None = None, batching: str = "auto",
             controller: Controller = PAPER, own=None,
             progress: Callable[[int], None] | None = None):
    """Jitted rollout of one scenario or a batch: ``(Metrics, Trajectory | None)``.

    ``params`` leaves scalars or of the batch shape ``B``; ``scn`` leaves ``(*B, n)``
    (``(n,)``: one scenario, broadcast against batched params); every metric ``(*B)``, the
    trajectory (``sim.record_every > 0``) ``t (*B, T)`` and ``px, py, vx, vy (*B, T, n)``.
    ``model`` defaults to :data:`swarm_jax.params.DEFAULT_MODEL`, the reading ``swarm-sim`` runs;
    ``sim`` to :class:`~swarm_jax.params.SimOptions` ``()`` (12 000 steps of 0.05 s,
    semi-implicit Euler).
    Concrete parameters and scenarios are validated first, in the scenario's dtype
    (:func:`swarm_jax.params.validate_params`, :func:`swarm_jax.scenarios.validate_scenario`);
    under ``jax.jit`` or ``jax.vmap`` (traced inputs) validation is left to the caller.

    Transformations: ``jax.jit``, ``jax.vmap`` and ``jax.grad`` apply. Called at the top level,
    the program is compiled with :data:`COMPILER_OPTIONS`; inside a transformation it is a
    plain nested ``jax.jit`` and the outer program's options apply (JAX takes them on the
    outermost jit only): ``swarm_jax.rollout.jit(simulate, static_argnames=...)`` gives a
    jitted ``simulate`` with this project's options, the same bits as ``simulate`` (a plain
    ``jax.jit``, or a bare ``jax.vmap``, compiles with XLA's defaults: on a CPU with AVX-512
    some last bits differ).

    ``batching``: how the batch is laid out (:func:`make_rollout`): ``auto`` (the default)
    decides by the scene's shapes (:func:`layout`): ``minor_axis`` for small scenes such as the
    paper's (variants on the vector lanes, padded to :data:`LANES`), ``per_variant`` for large
    ones (one variant at a time, robots on the lanes: a single run costs one variant, not 64).
    Either way a variant's bits do not depend on its batch. ``vmap``: the reference.

    ``controller``: the control law (:class:`swarm_jax.controller.Controller`; default the
    paper's, eq. 8) and ``own`` its own params pytree (shared by the batch); the limits, the
    integrator and the metrics are the same for every law.

    ``progress``: ``progress(steps)`` is called on the host with the steps done after every
    block of ``sim.metric_every`` steps of the run (the program then carries a callback, and
    is compiled apart; overflow reruns report nothing; under ``per_variant`` each variant
    reports its own steps in turn). Top level, not ``vmap``. The results are the same bits
    with it and without it.

    The horizon is data of the program (:meth:`~swarm_jax.params.SimOptions.program`): runs
    that differ in ``sim.n_steps`` alone, with no trajectory recorded, run one compiled
    program, each with the bits of a program compiled for its horizon.

    ``sim.neighbours`` is decided here (``auto``: by the scenario's size) and the neighbour
    lists are sized from the scenario (:func:`swarm_jax.neighbours.resolve`). A variant whose
    lists overflow is rerun, alone, with the overflowing capacities doubled until it fits; its
    results are then the bits a run with those capacities from the start would give (the
    capacities change no number while nothing overflows), so no result is ever truncated.
    Inside a transformation the neighbour path cannot rerun, so ``auto`` runs dense there.

    The first call turns on the persistent compilation cache (:mod:`swarm_jax.compilation_cache`:
    ``$SWARM_JAX_COMPILATION_CACHE``, default ``~/.cache/swarm_jax/xla``), unless one was chosen.
    """
    use_default_compilation_cache()  # a program compiled by an earlier process is read back
    model = DEFAULT_MODEL if model is None else model
    sim = SimOptions() if sim is None else sim
    check_arguments(params, scn, model, sim)
    check_batching(batching)
    if not isinstance(controller, Controller):
        raise SwarmJaxError(f"controller must be a swarm_jax.controller.Controller, got "
                            f"{type(controller).__name__}")
    top = _top_level((params, scn, own))
    if progress is not None and not (top and batching != "vmap"):
        raise SwarmJaxError("simulate(progress=...) reports under the minor_axis and "
                            "per_variant batchings at the top level (not batching='vmap', "
                            "not under jax.jit, jax.vmap or jax.grad)")
    ask = progress is not None
    concrete = top
    if _concrete(scn):
        validate_scenario(scn)
    if _concrete(params):
        _validate(params, dtype=scn.robot_x.dtype)  # in the run's dtype
    params = as_arrays(params, scn.robot_x.dtype)
    if concrete:
        sim = N.resolve(sim, scn, params)
    elif sim.neighbours == "auto":
        sim = dataclasses.replace(sim, neighbours="dense")
    if sim.neighbours == "dense":
        with reporting(progress):
            out = _run(params, scn, own, model, sim, batching, controller, top, ask)
            if ask:  # the callbacks come while it runs: wait for it in here
                jax.block_until_ready(out)
        return out.metrics, out.trajectory
    if not concrete:
        raise ValueError("sim.neighbours='cells' under jax.jit, jax.vmap or jax.grad: the "
                         "neighbour lists are sized and their overflows rerun from concrete "
                         "inputs; call simulate outside the transformation, or use "
                         "make_rollout (its Rollout.overflow)")
    N.check_params(params)
    with reporting(progress):
        out = _run(params, scn, own, model, sim, batching, controller, progress=ask)
        if ask:
            jax.block_until_ready(out)
    return _rerun_overflows(params, scn, model, sim, batching, out, controller, own)


def _rerun_overflows(params, scn, model, sim, batching, out: Rollout, controller=PAPER,
                     own=None):
    """``(metrics, trajectory)`` of ``out`` with every variant flagged in ``out.overflow``
    rerun alone under :func:`swarm_jax.neighbours.rerun_overflows` (the one policy, the sweep
    engine's too) and its results spliced in."""
    batch = batch_shape(params, scn)
    v = math.prod(batch)
    flat = lambda x, nd: jnp.reshape(  # noqa: E731
        jnp.broadcast_to(x, batch + x.shape[x.ndim - nd:]), (v,) + x.shape[x.ndim - nd:])
    flat_p = jax.tree_util.tree_map(lambda x: flat(x, 0), params)
    scn_nd = scn.robot_x.ndim - 1
    flat_s = jax.tree_util.tree_map(lambda x: flat(x, x.ndim - scn_nd), scn)
    res = jax.tree_util.tree_map(lambda x: np.array(jnp.reshape(x, (v,) + x.shape[len(batch):])),
                                 (out.metrics, out.trajectory))

    def rerun(todo: np.ndarray, sim: SimOptions) -> np.ndarray:
        sub = lambda tree: jax.tree_util.tree_map(lambda x: x[jnp.asarray(todo)], tree)  # noqa: E731
        again = _run(sub(flat_p), sub(flat_s), own, model, sim, batching, controller)
        for dst, src in zip(jax.tree_util.tree_leaves(res),
                            jax.tree_util.tree_leaves((again.metrics, again.trajectory)),
                            strict=True):
            dst[todo] = np.asarray(src)
        return np.asarray(again.overflow)

    N.rerun_overflows(np.asarray(out.overflow).reshape(v), sim, scn.n_robots, scn.n_obstacles,
                      rerun)
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x.reshape(batch + x.shape[1:])), res)
