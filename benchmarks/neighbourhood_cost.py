"""The ``neighbourhood`` reading of the shared obstacle term against ``mean``: wall time per step.

    python -m benchmarks.neighbourhood_cost [--size 64:256] [--batch 4] [--steps 20]
        [--repeats 3] [--paths dense cells] [--hlo DIR]

The scene is :func:`benchmarks.neighbours.scene` (``N`` lattice robots crossing ``M`` uniform
obstacle points, one scene per variant), Table I gains without limits, semi-implicit Euler.
For each path (``dense``: sums over every robot and obstacle; ``cells``: the neighbour lists)
and each reading it compiles the rollout (:func:`swarm_jax.rollout.make_rollout`), times it
(best of ``--repeats`` calls after a warm-up) and prints the wall time per step and the ratio
``neighbourhood / mean``. ``--hlo DIR`` writes each optimized program there and prints its
count of fusions. The machine's load average is printed at the start and the end: on a shared
machine the absolute times move with it.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import time
from pathlib import Path

from benchmarks.common import configure_jax


def time_rollout(model, sim, params, scn, repeats: int, hlo: Path | None, name: str) -> dict:
    """Compile and time ``make_rollout(model, sim)`` on ``(params, scn)``."""
    import jax
    import numpy as np

    from swarm_jax.rollout import jit, make_rollout

    fn = jit(make_rollout(model, sim))
    t0 = time.perf_counter()
    compiled = fn.lower(params, scn).compile()
    compile_s = time.perf_counter() - t0
    rec = {"compile_s": compile_s}
    if hlo is not None:
        text = compiled.as_text()
        hlo.mkdir(parents=True, exist_ok=True)
        (hlo / f"{name}.hlo.txt").write_text(text)
        rec["fusions"] = len(re.findall(r"^\s*\S+ = \S+ fusion\(", text, re.M))
    out = jax.block_until_ready(compiled(params, scn))  # warm-up
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(params, scn))
        runs.append(time.perf_counter() - t0)
    rec.update(runs_s=runs, per_step_ms=1e3 * min(runs) / sim.n_steps,
               overflow=np.asarray(out.overflow).tolist() if out.overflow is not None else None)
    return rec


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="64:256", help="N:M, robots and obstacle points")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--paths", nargs="+", default=["dense", "cells"],
                    choices=["dense", "cells"])
    ap.add_argument("--hlo", type=Path, default=None,
                    help="write each optimized HLO program into this folder")
    args = ap.parse_args(argv)
    n, m = (int(v) for v in args.size.split(":"))
    configure_jax(1)

    from benchmarks.neighbours import _params, scene
    from swarm_jax import neighbours as N
    from swarm_jax.params import DEFAULT_MODEL, SimOptions

    print(f"load average at start: {os.getloadavg()}", flush=True)
    params, scn = _params(args.batch), scene(n, m, args.batch)
    rows = {}
    for path in args.paths:
        sim = N.resolve(SimOptions(n_steps=args.steps, neighbours=path), scn, params)
        for reading in ("mean", "neighbourhood"):
            model = dataclasses.replace(DEFAULT_MODEL, obstacle_sum=reading)
            name = f"{path}-{reading}"
            rec = time_rollout(model, sim, params, scn, args.repeats, args.hlo, name)
            rows[name] = rec
            print(f"{name:>20}: {rec['per_step_ms']:8.2f} ms/step (best of "
                  f"{[round(r, 3) for r in rec['runs_s']]} s for {args.steps} steps), compile "
                  f"{rec['compile_s']:.1f} s, fusions {rec.get('fusions')}, overflow "
                  f"{rec['overflow']}", flush=True)
        ratio = rows[f"{path}-neighbourhood"]["per_step_ms"] / rows[f"{path}-mean"]["per_step_ms"]
        print(f"{path}: neighbourhood / mean = {ratio:.2f}x", flush=True)
    print(f"load average at end: {os.getloadavg()}", flush=True)
    return rows


if __name__ == "__main__":
    main()
