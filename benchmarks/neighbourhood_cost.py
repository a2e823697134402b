"""The ``neighbourhood`` reading of the shared obstacle term against ``mean``: wall time per step.

    python -m benchmarks.neighbourhood_cost [--size 64:256] [--batch 4] [--steps 20]
        [--repeats 3] [--paths dense cells] [--scene uniform|maze] [--before] [--hlo DIR]
    python -m benchmarks.neighbourhood_cost --simulate 3000 [--before]

The scene is :func:`benchmarks.neighbours.scene` (``N`` lattice robots crossing ``M`` uniform
obstacle points, one scene per variant), Table I gains without limits, semi-implicit Euler.
For each path (``dense``: sums over every robot and obstacle; ``cells``: the neighbour lists)
and each reading it compiles the rollout (:func:`swarm_jax.rollout.make_rollout`), times it
(best of ``--repeats`` calls after a warm-up) and prints the wall time per step and the ratio
``neighbourhood / mean``. ``--scene maze``: two mazes of 3 x 3 cells of 200
(:mod:`swarm_jax.maps`, seeds 0 and 1, ``--batch`` and ``M`` ignored), the
scenes of ``docs/sharing.py``. ``--before`` also times, on the lists, the formulation before
(``z`` gathered outside any loop, which XLA:CPU fused with the obstacle sum producing it).
``--simulate STEPS``: instead, one public ``simulate`` call per reading (``mean``, ``own``,
``neighbourhood``; calibrated gains and limits) on the 64-robot scenes of ``docs/sharing.py``
(two forests, two mazes), wall time including the lists' overflow reruns (logged at level
INFO) and compiles (those not read back from the persistent compilation cache).
``--hlo DIR`` writes each optimized program there and prints its count of fusions. The
machine's load average is printed at the start and the end: on a shared machine the absolute
times move with it.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

from benchmarks.common import configure_jax, time_rollout


def gathered_outside(z, k, w, g, robots=None):
    """``neighbourhood_mean`` as it was on the lists: ``z`` gathered outside any loop."""
    import jax.numpy as jnp
    from jax import lax

    from swarm_jax import fields as F
    from swarm_jax.neighbours import take

    assert robots is not None, "the lists' formulation only"
    dt = k.px.dtype
    j, pxj, pyj, _, _, mj = robots.others
    at = jnp.maximum(j, 0)

    def member(pxj, pyj, mj, zr, zi):
        d = F.unit(k.px - pxj, k.py - pyj)[0]
        c = F.linked(d, g) & w.rmask & mj
        return lax.complex(jnp.where(c, zr, 0.0), jnp.where(c, zi, 0.0)), c.astype(dt)

    near, count = robots.fold(member, (pxj, pyj, mj, take(z.real, at), take(z.imag, at)),
                              lambda a, b: (a[0] + b[0], a[1] + b[1]))
    total = jnp.where(w.rmask, z, 0.0) + near
    count = w.rmask.astype(dt) + count
    return total / jnp.maximum(count, 1.0)


def simulate_scenes(steps: int, before: bool) -> dict:
    """Wall time of ``simulate`` per reading on the 64-robot scenes of ``docs/sharing.py``."""
    import logging

    import jax

    import swarm_jax as sj
    from swarm_jax import controller as C
    from swarm_jax import maps as MP
    from swarm_jax import scenarios as S
    from swarm_jax.rollout import _simulate_fn

    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    logging.getLogger("jax").setLevel(logging.WARNING)
    n = 64
    specs = [MP.MapSpec(family="forest", n_robots=n, size=(800.0, 500.0), rotation="random"),
             MP.MapSpec(family="maze", n_robots=n, maze_cells=(3, 3), maze_cell=200.0)]
    scn = S.stack([MP.make_batch(spec, 0, 2) for spec in specs])
    sim = sj.SimOptions(n_steps=steps, record_every=10)
    cases = [("mean", None), ("own", None), ("neighbourhood", None)]
    if before:
        cases.append(("neighbourhood", "before"))
    walls = {}
    for reading, variant in cases:
        model = dataclasses.replace(sj.ModelOptions(), obstacle_sum=reading)
        name = reading + (f"-{variant}" if variant else "")
        saved = C.neighbourhood_mean
        if variant == "before":
            C.neighbourhood_mean = gathered_outside
        # simulate keeps its traced programs by (model, sim): trace the patched law anew
        _simulate_fn.cache_clear()
        jax.clear_caches()
        try:
            t0 = time.perf_counter()
            sj.simulate(sj.Params(), scn, model, sim)
            walls[name] = time.perf_counter() - t0
        finally:
            C.neighbourhood_mean = saved
            _simulate_fn.cache_clear()
            jax.clear_caches()
        print(f"{name:>20}: {walls[name]:.1f} s for {steps} steps", flush=True)
    return walls


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="64:256", help="N:M, robots and obstacle points")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--paths", nargs="+", default=["dense", "cells"],
                    choices=["dense", "cells"])
    ap.add_argument("--scene", choices=["uniform", "maze"], default="uniform")
    ap.add_argument("--before", action="store_true",
                    help="also time the lists' formulation before (z gathered outside a loop)")
    ap.add_argument("--simulate", type=int, default=None, metavar="STEPS",
                    help="time simulate on docs/sharing.py's 64-robot scenes instead")
    ap.add_argument("--hlo", type=Path, default=None,
                    help="write each optimized HLO program into this folder")
    args = ap.parse_args(argv)
    n, m = (int(v) for v in args.size.split(":"))
    configure_jax(1)
    if args.simulate is not None:
        print(f"load average at start: {os.getloadavg()}", flush=True)
        walls = simulate_scenes(args.simulate, args.before)
        print(f"load average at end: {os.getloadavg()}", flush=True)
        return walls

    from benchmarks.neighbours import _params, scene
    from swarm_jax import controller as C
    from swarm_jax import neighbours as N
    from swarm_jax.params import DEFAULT_MODEL, SimOptions

    print(f"load average at start: {os.getloadavg()}", flush=True)
    if args.scene == "maze":
        from swarm_jax import maps as MP

        scn = MP.make_batch(MP.MapSpec(family="maze", n_robots=n, maze_cells=(3, 3),
                                       maze_cell=200.0), 0, 2)
        args.batch = scn.robot_x.shape[0]
        print(f"mazes: {scn.robot_x.shape[1]} robots, {scn.obstacle_x.shape[1]} wall points",
              flush=True)
        params = _params(args.batch)
    else:
        params, scn = _params(args.batch), scene(n, m, args.batch)
    rows = {}
    for path in args.paths:
        sim = N.resolve(SimOptions(n_steps=args.steps, neighbours=path), scn, params)
        cases = [("mean", None), ("neighbourhood", None)]
        if args.before and path == "cells":
            cases.append(("neighbourhood", "before"))
        for reading, variant in cases:
            model = dataclasses.replace(DEFAULT_MODEL, obstacle_sum=reading)
            name = f"{path}-{reading}" + (f"-{variant}" if variant else "")
            saved = C.neighbourhood_mean
            if variant == "before":
                C.neighbourhood_mean = gathered_outside
            try:
                rec = time_rollout(model, sim, params, scn, args.repeats, args.hlo, name)
            finally:
                C.neighbourhood_mean = saved
            rows[name] = rec
            print(f"{name:>20}: {rec['per_step_ms']:8.2f} ms/step (best of "
                  f"{[round(r, 3) for r in rec['runs_s']]} s for {args.steps} steps), compile "
                  f"{rec['compile_s']:.1f} s, fusions {rec.get('fusions')}, overflow "
                  f"{rec['overflow']}", flush=True)
        for name in rows:
            if name.startswith(f"{path}-neighbourhood"):
                ratio = rows[name]["per_step_ms"] / rows[f"{path}-mean"]["per_step_ms"]
                print(f"{name} / mean = {ratio:.2f}x", flush=True)
    print(f"load average at end: {os.getloadavg()}", flush=True)
    return rows


if __name__ == "__main__":
    main()
