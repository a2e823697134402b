"""The scenario generators' compiler options against XLA's defaults: compile seconds and bits.

    python -m benchmarks.generator_options [--x64] [--variants] [--seeds 0 7 123] [--families ...]

For every procedural family (``swarm_jax.scenarios.make_scenario``), the batched generator
``make_batch`` runs (one block of ``GENERATOR_BLOCK`` keys) is compiled twice, the compilation
cache off: with :data:`swarm_jax.scenarios.GENERATOR_OPTIONS` and with XLA's defaults, and once
more at LLVM optimisation level 0 for comparison, in an order that alternates by family. Prints
each compile's seconds and whether every leaf of every seed's block (two blocks each: keys 0-63
and 64-127) has the same bits as the defaults' (``np.array_equal``); exits 1 if the project's
options differ anywhere. ``--x64``: the float64 generators; ``--variants``: each family under
other specs too (:data:`VARIANTS`).
"""

from __future__ import annotations

import argparse
import functools
import sys
import time

FAMILIES = ("u_trap", "wall", "l_shape", "clutter", "open")

#: ``--variants``: specs beside each family's default (swarm sizes, obstacle slots, a fixed
#: rotation, no jitter, other ranges), so that shapes and constants other than the defaults'
#: are compiled too
VARIANTS = ({"n_robots": 3, "n_obstacles": 8}, {"n_robots": 9, "n_obstacles": 40},
            {"n_robots": 16, "n_obstacles": 100, "rotation": "cw"},
            {"position_jitter": 0.0, "orientation_deg": (0.0, 0.0), "cluster_size": 30.0},
            {"mouth_width": (60.0, 200.0), "depth": (20.0, 120.0), "spacing": (10.0, 30.0)})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--x64", action="store_true", help="float64")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 7, 123])
    ap.add_argument("--families", nargs="+", choices=FAMILIES, default=list(FAMILIES))
    ap.add_argument("--variants", action="store_true",
                    help="also each family under the specs of VARIANTS")
    a = ap.parse_args(argv)
    from benchmarks.common import configure_jax

    configure_jax(devices=1, x64=a.x64)
    import jax
    import numpy as np

    from swarm_jax import scenarios as S

    jax.config.update("jax_enable_compilation_cache", False)
    sets = {"project": S.GENERATOR_OPTIONS.get(jax.default_backend()), "defaults": None,
            "level 0": {"xla_backend_optimization_level": 0}}
    differs = False
    specs = [(fam, {}) for fam in a.families]
    if a.variants:
        specs += [(fam, v) for fam in a.families for v in VARIANTS]
    for i, (fam, over) in enumerate(specs):
        spec = S.ScenarioSpec(family=fam, **over)
        fn = jax.vmap(functools.partial(S.make_scenario, spec=spec))
        keys = [S._block_keys(jax.random.PRNGKey(seed), np.int32(start))
                for seed in a.seeds for start in (0, S.GENERATOR_BLOCK)]
        outs, line = {}, [f"{fam:8s}" + (f" {over}" if over else "")]
        # the sets' order alternates by family: a process's first compile is no one set's
        for name, opts in (list(sets.items()) if i % 2 == 0 else list(sets.items())[::-1]):
            t0 = time.perf_counter()
            compiled = jax.jit(fn, compiler_options=opts).lower(keys[0]).compile()
            line.append(f"{name} {time.perf_counter() - t0:5.2f} s")
            outs[name] = [jax.tree_util.tree_leaves(compiled(k)) for k in keys]
        same = {name: all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
                          for got, ref in zip(o, outs["defaults"], strict=True)
                          for x, y in zip(got, ref, strict=True))
                for name, o in outs.items() if name != "defaults"}
        differs |= not same["project"]
        line.append("bits as the defaults': " + ", ".join(f"{k} {v}" for k, v in same.items()))
        print("  ".join(line), flush=True)
    print(f"{'float64' if a.x64 else 'float32'}, seeds {a.seeds}, two blocks each: the project's "
          f"options {'DIFFER' if differs else 'give the same bits everywhere'}")
    return 1 if differs else 0


if __name__ == "__main__":
    sys.exit(main())
