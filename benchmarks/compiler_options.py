"""XLA:CPU options against the project's: compile seconds, run speed and the bits of the results.

    python -m benchmarks.compiler_options                        # the core case, float32
    python -m benchmarks.compiler_options --scene 16:24 --batch 256 --steps 400
    python -m benchmarks.compiler_options --x64 --batch 1024
    python -m benchmarks.compiler_options --options legacy_emitters w256 --rounds 3
    python -m benchmarks.compiler_options --scene 9:35 --batch 16 --steps 200 --neighbours cells

``swarm_jax.simulate`` on one scene (``paper``: the paper's U-trap; ``N:M``: a clutter scene of
N robots among M obstacles) with ``--batch`` variants (``c1`` and ``k_2j`` spread over the batch)
and ``--steps`` steps on the dense path (``--neighbours cells``: on the neighbour lists), one
CPU device, the compilation cache off. Each option set is compiled afresh and run twice per
round, the sets taking turns for ``--rounds`` rounds so that a shared machine's slow phases
hit each; prints every round and, per set, the median
compile seconds and the best run's swarm-steps/s, and whether every metric and the whole
trajectory equal the project's options' bit for bit (``np.array_equal``). An option a set
names is added to :data:`swarm_jax.rollout.COMPILER_OPTIONS` (``none``: XLA's defaults).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

#: option sets, each added to the project's options (``none`` replaces them)
OPTIONS = {
    "project": {},
    "legacy_emitters": {"xla_cpu_use_fusion_emitters": False},
    "w256": {"xla_cpu_prefer_vector_width": 256},
    "cheap_llvm": {"xla_llvm_disable_expensive_passes": True},
    "fast_compile": {"xla_cpu_opt_preset": "CPU_OPT_PRESET_FAST_COMPILE"},
    "O1": {"xla_backend_optimization_level": 1},
    "O2": {"xla_backend_optimization_level": 2},
    "region_copies": {"xla_cpu_copy_insertion_use_region_analysis": True},
    "concurrency_scheduler": {"xla_cpu_enable_concurrency_optimized_scheduler": True},
    "none": None,
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="paper", help="paper or N:M")
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--x64", action="store_true", help="float64")
    ap.add_argument("--neighbours", default="dense", choices=["dense", "cells"])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--options", nargs="+", choices=sorted(set(OPTIONS) - {"project"}),
                    default=["legacy_emitters"], help="the sets beside the project's")
    a = ap.parse_args(argv)
    from benchmarks.common import configure_jax

    configure_jax(devices=1, x64=a.x64)
    os.environ["SWARM_JAX_COMPILATION_CACHE"] = ""  # compile every program
    import jax
    import numpy as np
    from jax import monitoring

    import swarm_jax as sj
    from swarm_jax import rollout as R
    from swarm_jax import scenarios as S
    from swarm_jax.params import replace_flat

    jax.config.update("jax_enable_compilation_cache", False)
    compiles: list[float] = []
    monitoring.register_event_duration_secs_listener(
        lambda e, d, **_: compiles.append(d)
        if e == "/jax/core/compile/backend_compile_duration" else None)
    project = dict(R.COMPILER_OPTIONS["cpu"])
    if a.scene == "paper":
        scn = sj.paper_u_trap()
    else:
        n, m = (int(x) for x in a.scene.split(":"))
        scn = S.take(S.make_batch(S.ScenarioSpec(family="clutter", n_robots=n, n_obstacles=m,
                                                 cluster_size=80.0), seed=3, count=1), 0)
    sim = sj.SimOptions(n_steps=a.steps, metric_every=10, neighbours=a.neighbours)
    p = replace_flat(sj.Params(), **{"gains.c1": np.linspace(0.0, 1.6, a.batch),
                                     "gains.k_2j": np.linspace(0.8, 1.6, a.batch)})
    sets = ["project", *a.options]
    seen: dict[str, dict] = {s: {"compile": [], "run": [], "leaves": None} for s in sets}
    for rnd in range(a.rounds):
        for name in sets:
            extra = OPTIONS[name]
            R.COMPILER_OPTIONS["cpu"] = {} if extra is None else {**project, **extra}
            R._simulate_fn.cache_clear()
            jax.clear_caches()
            compiles.clear()
            jax.block_until_ready(sj.simulate(p, scn, sim=sim))
            compile_s = sum(compiles)
            runs = []
            for _ in range(2):
                t0 = time.perf_counter()
                out = jax.block_until_ready(sj.simulate(p, scn, sim=sim))
                runs.append(time.perf_counter() - t0)
            leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(out)]
            s = seen[name]
            s["compile"].append(compile_s)
            s["run"].append(min(runs))
            s["leaves"] = s["leaves"] or leaves
            print(f"round {rnd + 1} {name:16s} compile {compile_s:6.2f} s, run {min(runs):7.3f} s "
                  f"(load {os.getloadavg()[0]:.1f})", flush=True)
    ref = seen["project"]["leaves"]
    print(f"{a.scene}, {a.neighbours} path, {a.batch} variants x {a.steps} steps, "
          f"{'float64' if a.x64 else 'float32'}, one device:")
    for name in sets:
        s = seen[name]
        same = all(np.array_equal(x, y, equal_nan=True)
                   for x, y in zip(ref, s["leaves"], strict=True))
        print(f"  {name:16s} compile {statistics.median(s['compile']):6.2f} s (median), "
              f"{a.batch * a.steps / min(s['run']):.2e} swarm-steps/s (best run), "
              f"{'the same bits as' if same else 'other bits than'} the project's options")
    return 0


if __name__ == "__main__":
    sys.exit(main())
