"""A sweep's chunk program on two CPU devices: XLA's partitioning of the whole chunk against one
loop per device (``jax.shard_map``), and one device, side by side in one process.

    python -m benchmarks.chunk_partitioning [--sweep default] [--rounds 6] [-- OVERRIDE ...]

The study of ``--sweep`` (with the overrides) is built as ``swarm-sweep`` builds it; its first
reading's chunk program is made three ways from :func:`swarm_jax.sweep.make_chunk_fn`, each with
the project's compiler options: on one device; on two with the inputs split along the batch and
XLA's SPMD partitioner splitting the program (``jit`` with shardings, what the engine did
before); on two as one loop per device over its half (``shard_map``, the engine's). Each is
compiled with the compilation cache off (seconds printed), then the three run one full chunk
of the engine's size in turn for ``--rounds`` rounds; prints the median and fastest
swarm-steps/s and whether every metric of every variant has the same bits in all three
(``np.array_equal``).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default="default")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args(argv)
    from benchmarks.common import configure_jax

    configure_jax(devices=2)
    import jax
    import jax.numpy as jnp
    import numpy as np

    from swarm_jax import config as C
    from swarm_jax.metrics import METRIC_NAMES
    from swarm_jax.params import as_arrays
    from swarm_jax.rollout import LANES, jit
    from swarm_jax.sweep import make_chunk_fn
    from swarm_jax.sweep.program import (
        _chunk_program,
        _neighbour_sim,
        padded_tables,
        program_reading,
        variant_indices,
    )

    jax.config.update("jax_enable_compilation_cache", False)
    study = C.study(C.compose("swarm_sweep", f"sweep={a.sweep}", *a.overrides))
    points, _ = study.space.points(study.base)
    dtype = study.scenarios.batch.robot_x.dtype
    pts = {k: jnp.asarray(v, dtype) for k, v in points.items()}
    pts_in, scn_in = padded_tables(pts, study.scenarios.batch)
    key, values = program_reading(study.readings[0].model, study.controller)
    values = None if values is None else as_arrays(values, dtype)
    base = as_arrays(study.reading_params[0], dtype)
    # the engine's program options and its horizon as data
    sim = _neighbour_sim(study.sim, study.scenarios.batch, base, pts).program()
    horizon = study.sim.horizon()
    n_s = study.scenarios.size
    n_var = len(next(iter(points.values()))) * n_s
    c = min(n_var, 2048) // (2 * LANES) * (2 * LANES) or 2 * LANES  # the engine's lane blocks
    v = np.arange(c) % n_var
    devs = tuple(jax.devices())
    programs, args = {}, {}
    for name, dv in (("one device", devs[:1]), ("two, partitioned", devs),
                     ("two, shard_map", devs)):
        # the engine's chunk program on these devices (one device; on two, one loop per
        # device, shard_map), and beside it the same chunk function partitioned by XLA
        # (jit with shardings), as the engine made it before
        fn, rep, bat = _chunk_program(key, sim, tuple(points), dv, study.controller,
                                      study.scenarios.batching)
        if name == "two, partitioned":
            chunk = make_chunk_fn(key, sim, tuple(points), study.controller,
                                  study.scenarios.batching)
            fn = jit(chunk, in_shardings=(rep, rep, rep, bat, bat, rep, rep, rep),
                     out_shardings=bat)
        args[name] = (base, pts_in, scn_in, *variant_indices(v, n_s, bat), study.own, values,
                      horizon)
        t0 = time.perf_counter()
        programs[name] = fn.lower(*args[name]).compile()
        print(f"{name:18s} compiled in {time.perf_counter() - t0:5.1f} s", flush=True)
    outs = {n: jax.block_until_ready(programs[n](*args[n])) for n in programs}
    if sim.neighbours == "cells":
        outs = {n: o[0] for n, o in outs.items()}
    first = outs["one device"]
    same = all(np.array_equal(np.asarray(getattr(first, f)), np.asarray(getattr(o, f)),
                              equal_nan=True) for o in outs.values() for f in METRIC_NAMES)
    times: dict = {n: [] for n in programs}
    for r in range(a.rounds):
        for n in programs:
            t0 = time.perf_counter()
            jax.block_until_ready(programs[n](*args[n]))
            times[n].append(time.perf_counter() - t0)
        print(f"round {r + 1}: " + ", ".join(f"{n} {t[-1]:.2f} s" for n, t in times.items()),
              flush=True)
    work = c * study.sim.n_steps
    print(f"{a.sweep}: a chunk of {c} variants x {study.sim.n_steps} steps, {a.rounds} rounds "
          "(swarm-steps/s, median / fastest):")
    for n, t in times.items():
        print(f"  {n:18s} {work / statistics.median(t):.3g} / {work / min(t):.3g}")
    print(f"  every metric the same bits in the three: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
