"""How many memory maps a compiled rollout program keeps, against the system's limit.

    python -m benchmarks.memory_maps [--programs 4]

Compiles ``--programs`` rollout programs of the paper's U-trap (64 variants, 200 steps, each
under another reading, so that each is its own program; the compilation cache off) in one
process, printing the process's memory maps (lines of ``/proc/self/maps``) after each, once
more after every reference to them is dropped, and after the sweep engine's release of its
programs (``jax.clear_caches``), and ``vm.max_map_count``. A process that holds
more programs than the limit allows fails in LLVM with "Cannot allocate memory": what a study
of one program per reading once met with the calibration's 144 readings; a study now releases
its programs past ``swarm_jax.sweep.engine.PROGRAMS_HELD``. Linux only.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import itertools
import os
import sys
from pathlib import Path


def _maps() -> int:
    with open("/proc/self/maps") as f:
        return sum(1 for _ in f)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--programs", type=int, default=4)
    args = ap.parse_args(argv)
    os.environ["SWARM_JAX_COMPILATION_CACHE"] = ""
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    import jax.numpy as jnp

    import swarm_jax as sj
    from swarm_jax import rollout as R
    from swarm_jax.controller import PAPER
    from swarm_jax.params import PAPER_LITERAL, Params, SimOptions

    limit = Path("/proc/sys/vm/max_map_count").read_text().strip()
    scn = sj.paper_u_trap()
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (64,) + x.shape), scn)
    fn = R._simulate_fn(True)
    readings = itertools.product(("sum", "mean", "own", "neighbourhood"),
                                 ("per_obstacle", "sum_sensed"), ("vector_sum", "sum_of_norms"))
    held, before = [], _maps()
    print(f"vm.max_map_count {limit}; memory maps at the start {before}", flush=True)
    for i, (obstacle_sum, force, norm) in zip(range(args.programs), readings, strict=False):
        model = dataclasses.replace(PAPER_LITERAL, obstacle_sum=obstacle_sum,
                                    rotation_gain_force=force, rotation_gain_norm=norm)
        held.append(fn.lower(Params(), batch, None, None, model=model,
                             sim=SimOptions(n_steps=200), batching="minor_axis",
                             controller=PAPER).compile())
        now = _maps()
        print(f"{i + 1} programs held: {now} maps ({(now - before) / (i + 1):.0f} per program)",
              flush=True)
    held.clear()
    gc.collect()
    print(f"every reference dropped: {_maps()} maps", flush=True)
    from swarm_jax.sweep import engine

    engine._release_programs()  # what a study does past engine.PROGRAMS_HELD programs
    gc.collect()
    print(f"after the sweep engine's release (JAX's caches cleared): {_maps()} maps", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
