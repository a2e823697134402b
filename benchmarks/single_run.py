"""A single run and small batches of a large scene, in each batch layout, through the public
``simulate``.

    python -m benchmarks.single_run [--sizes 256:941] [--steps 200] [--batches 1,64]
        [--layouts minor_axis,per_variant] [--neighbours auto|dense|cells] [--repeats 3]
        [--cache] [--out benchmarks/results/single_run.json]

A size ``N:M`` is the scene of :mod:`benchmarks.neighbours` (``N`` lattice robots among ``M``
uniform obstacle points, the target across the field); a batch of ``B`` is ``B`` copies of
that one scene and its parameters (Table I gains, no actuator limits), so every layout computes
the same variants. ``minor_axis`` puts variants on the vector lanes, padded to
``swarm_jax.LANES`` (a batch of 1 costs what 64 cost); ``per_variant`` runs one variant at a
time with the robots on the lanes (what ``batching="auto"`` picks for scenes of at least
``swarm_jax.rollout.LAYOUT_PAIRS`` dense pairs).

For each size, layout and batch it prints: the wall time per call after compiling (median of
``--repeats`` calls), the cost per variant (that time over the batch), the compile time (the
first call less a later one; 0 where the program was already compiled, as for a lane batch
of up to 64 after a single run, which is the same padded program) and the machine's load
average (``os.getloadavg``) before the row, since the 2-core CPU is shared. The persistent
compilation cache is off unless ``--cache`` (else a second run would time loading, not
compiling).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from benchmarks.common import RESULTS, configure_jax, machine, median_time, write_json


def _copies(n: int, m: int, batch: int):
    """``batch`` copies of the one ``N:M`` scene and its parameters (batch-major)."""
    import jax
    import jax.numpy as jnp

    from benchmarks.neighbours import _params, scene

    scn, p = scene(n, m, 1), _params(1)
    grow = lambda x: jnp.broadcast_to(x, (batch,) + x.shape[1:])  # noqa: E731
    return jax.tree_util.tree_map(grow, p), jax.tree_util.tree_map(grow, scn)


def measure(n: int, m: int, batch: int, layout: str, sim, repeats: int) -> dict:
    """One row: compile, warm, time ``simulate`` on ``batch`` copies in ``layout``."""
    import jax

    from swarm_jax.params import DEFAULT_MODEL
    from swarm_jax.rollout import simulate

    p, scn = _copies(n, m, batch)
    run = lambda: jax.block_until_ready(  # noqa: E731
        simulate(p, scn, DEFAULT_MODEL, sim, batching=layout))
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    run()
    first = time.perf_counter() - t0
    med, times = median_time(run, repeats)
    return {"n_robots": n, "n_obstacles": m, "layout": layout, "batch": batch,
            "n_steps": sim.n_steps, "wall_s": med, "walls_s": times,
            "per_variant_s": med / batch, "compile_s": max(first - med, 0.0), "load1": load}


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="256:941", help="N:M,N:M,... (robots:obstacles)")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--batches", default="1,64")
    ap.add_argument("--layouts", default="minor_axis,per_variant")
    ap.add_argument("--neighbours", default="auto", choices=["auto", "dense", "cells"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cache", action="store_true",
                    help="keep the persistent compilation cache on")
    ap.add_argument("--out", default=str(RESULTS / "single_run.json"))
    args = ap.parse_args(argv)
    try:
        sizes = [tuple(int(x) for x in s.split(":")) for s in args.sizes.split(",")]
        batches = [int(b) for b in args.batches.split(",")]
    except ValueError:
        ap.error(f"--sizes takes N:M,... and --batches B,... (integers), got {args.sizes!r}, "
                 f"{args.batches!r}")
    if any(len(s) != 2 or min(s) < 1 for s in sizes) or min(batches) < 1 or args.repeats < 1:
        ap.error("--sizes N:M need N, M >= 1; --batches and --repeats >= 1")
    layouts = args.layouts.split(",")
    from swarm_jax.rollout import BATCHING_CHOICES

    bad = [x for x in layouts if x not in BATCHING_CHOICES]
    if bad:
        ap.error(f"--layouts: {bad} not among {list(BATCHING_CHOICES)}")
    if not args.cache:
        os.environ["SWARM_JAX_COMPILATION_CACHE"] = ""
    configure_jax()
    from swarm_jax.params import SimOptions

    sim = SimOptions(n_steps=args.steps, metric_every=10, neighbours=args.neighbours)
    print(f"{args.steps} steps, neighbours={args.neighbours}, load average at start "
          f"{os.getloadavg()}")
    print(f"{'N:M':>10} {'layout':>12} {'batch':>6} {'wall/call s':>12} {'per variant s':>14} "
          f"{'compile s':>10} {'load':>5}")
    rows = []
    for n, m in sizes:
        for layout in layouts:
            for b in batches:
                r = measure(n, m, b, layout, sim, args.repeats)
                rows.append(r)
                print(f"{f'{n}:{m}':>10} {layout:>12} {b:>6} {r['wall_s']:>12.4f} "
                      f"{r['per_variant_s']:>14.5f} {r['compile_s']:>10.1f} {r['load1']:>5.1f}",
                      flush=True)
    write_json(Path(args.out), {"machine": machine(), "rows": rows})
    return rows


if __name__ == "__main__":
    main()
