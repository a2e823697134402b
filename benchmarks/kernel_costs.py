"""Where the compile of ``simulate``'s rollout program goes, kernel by kernel: XLA:CPU's own
timers, and its kernels' LLVM time by where they run.

    python -m benchmarks.kernel_costs [--size paper] [--batching minor_axis] [--steps 200]
    python -m benchmarks.kernel_costs --size 9:35 --neighbours cells   # on the neighbour lists

The program is compiled in a child process (``benchmarks.compile_time``'s program, the cache
off) with XLA's compile log on (``TF_CPP_VMODULE=ir_compiler=1,cpu_compiler=1``); this script
reads from that log the HLO passes' time, the whole compile's and every kernel's LLVM time,
and sorts the kernels by the compiled program's text: **in the loops** (the steps, the
blocks), **hoisted** (called by the entry computation but traced inside the scan: arithmetic
that XLA's loop-invariant code motion moved out of it, mostly on the parameters) and
**set-up and finalisation** (the entry computation's own: the state and the world laid out
before the scan, the metrics finalised after it). LLVM compiles the kernels in two threads,
so their times add to more than the wall time.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys

from benchmarks.compile_time import entry_calls

CHILD = """
import sys
import jax
from benchmarks import compile_time as C
jax.config.update("jax_enable_compilation_cache", False)
fn, args, _ = C.rollout_program(sys.argv[1], sys.argv[2], int(sys.argv[3]),
                                neighbours=sys.argv[4])
print("HLO_TEXT_FOLLOWS")
print(fn.lower(*args).compile().as_text())
"""

_UNIT = {"us": 1e-3, "ms": 1.0, "s": 1e3}


def _ms(value: str, unit: str) -> float:
    return float(value) * _UNIT[unit]


def where_kernels_run(hlo: str) -> dict[str, str]:
    """Kernel name -> ``hoisted`` (traced inside the scan) or ``set-up and finalisation``, for
    the kernels the entry computation calls (the others run in the loops)."""
    return {name: "hoisted" if "while/body" in op else "set-up and finalisation"
            for name, _, op in entry_calls(hlo)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="paper", help="N:M or paper")
    ap.add_argument("--batching", default="minor_axis", choices=["minor_axis", "per_variant"])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--neighbours", default="dense", choices=["dense", "cells"])
    args = ap.parse_args(argv)
    env = dict(os.environ, TF_CPP_MIN_LOG_LEVEL="0", SWARM_JAX_COMPILATION_CACHE="",
               TF_CPP_VMODULE="ir_compiler=1,cpu_compiler=1")
    run = subprocess.run([sys.executable, "-c", CHILD, args.size, args.batching,
                          str(args.steps), args.neighbours], env=env, capture_output=True,
                         text=True, check=True)
    hlo = run.stdout.split("HLO_TEXT_FOLLOWS", 1)[1]
    where = where_kernels_run(hlo)
    # the rollout program's part of the log (a clutter scene's generator compiles first)
    start = run.stderr.index("Compiling: jit_run")
    log = run.stderr[start:run.stderr.index("Compilation finished", start)]
    groups: dict[str, list[float]] = {}
    for name, value, unit in re.findall(
            r"Compiled LLVM module: (\S+) time: ([0-9.]+) (us|ms|s) ", log):
        base = name.replace("__compute_module_", "").replace("_kernel_module", "")
        groups.setdefault(where.get(base, "in the loops"), []).append(_ms(value, unit))
    passes = re.search(r"Running HLO passes on \[jit_run\] for CPU time: ([0-9.]+) (us|ms|s) ",
                       run.stderr)
    jit = re.search(r"Compiling \[jit_run\] for CPU using JIT time: ([0-9.]+) (us|ms|s) ",
                    run.stderr)
    total = sum(sum(t) for t in groups.values())
    print(f"{args.size} {args.batching}, {args.neighbours} path, {args.steps} steps: HLO passes "
          f"{_ms(*passes.groups()) / 1e3:.2f} s, code generation and LLVM "
          f"{_ms(*jit.groups()) / 1e3:.2f} s (wall)")
    print(f"  {sum(map(len, groups.values()))} LLVM modules, {total / 1e3:.2f} s of LLVM "
          f"(the threads' sum)")
    for group in ("in the loops", "hoisted", "set-up and finalisation"):
        t = groups.get(group, [])
        print(f"  {group:<24} {len(t):4d} kernels  {sum(t) / 1e3:5.2f} s  "
              f"(largest {max(t, default=0.0):.0f} ms)")
    return {g: (len(t), sum(t)) for g, t in groups.items()}


if __name__ == "__main__":
    main()
