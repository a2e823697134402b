"""Compile time of the rollout program behind :func:`swarm_jax.simulate`, by scene size, layout
and compiler options (the persistent compilation cache off, so every program is compiled).

    python -m benchmarks.compile_time                              # the paper U-trap
    python -m benchmarks.compile_time --sizes 4:12 16:24 --batching per_variant minor_axis
    python -m benchmarks.compile_time --options default none w256  # XLA:CPU options

``--sizes N:M`` are clutter scenes of N robots among M obstacles (``paper`` the paper's
U-trap), two variants, ``--steps`` steps (default 200, metrics every 10), the dense path.
Tracing, lowering and compiling are timed apart; each row gives the compiled program's kernels
(fused computations), how many of them run outside its loops, and the load average.
"""

from __future__ import annotations

import argparse
import os
import re
import time

OPTIONS = {
    "default": None,  # swarm_jax.rollout.COMPILER_OPTIONS as they are
    "none": {},
    "w256": {"xla_cpu_prefer_vector_width": 256, "xla_cpu_experimental_ynn_fusion_type": ""},
}


def _project_options() -> dict:
    from swarm_jax import rollout as R

    return dict(R.COMPILER_OPTIONS["cpu"])


_PROJECT: dict = {}


def scene(size: str):
    import swarm_jax as sj
    from swarm_jax import scenarios as S

    if size == "paper":
        return sj.paper_u_trap()
    n, m = (int(x) for x in size.split(":"))
    return S.make_batch(S.ScenarioSpec(family="clutter", n_robots=n, n_obstacles=m,
                                       cluster_size=80.0), seed=3, count=2)


def rollout_program(size: str, batching: str, steps: int, record_every: int = 0,
                    neighbours: str = "dense") -> tuple:
    """``(fn, args, batching)``: ``simulate``'s jitted rollout and the arguments it takes for
    the scene ``size`` (the batch padded as ``simulate`` pads it, the horizon as data; the
    trajectory recorded every ``record_every`` steps, 0: none), with the layout ``batching``
    and the pair path ``neighbours`` resolved (``cells``: the lists sized from the scene, as
    ``simulate`` sizes them)."""
    import swarm_jax as sj
    from swarm_jax import neighbours as N
    from swarm_jax import rollout as R

    scn, p = scene(size), sj.Params()
    sim = N.resolve(sj.SimOptions(n_steps=steps, metric_every=10, record_every=record_every,
                                  neighbours=neighbours), scn, sj.params.as_arrays(p))
    b = R.resolve_batching(batching, scn.n_robots, scn.n_obstacles)
    p, scn = (R.pad_to_lanes(p, scn, R.LANES) if b == "minor_axis"
              else (sj.params.as_arrays(p, scn.robot_x.dtype), scn))
    args = (p, scn, None, sim.horizon(), sj.DEFAULT_MODEL, sim.program(), b, R.PAPER)
    return R._simulate_fn(True), args, b


def time_compile(size: str, batching: str, options: str, steps: int) -> dict:
    """Trace, lower and compile ``simulate``'s rollout program once: seconds of each."""
    from swarm_jax import rollout as R

    R.COMPILER_OPTIONS["cpu"] = dict(_PROJECT if OPTIONS[options] is None else OPTIONS[options])
    R._simulate_fn.cache_clear()
    fn, args, b = rollout_program(size, batching, steps)
    t0 = time.perf_counter()
    traced = fn.trace(*args)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    compiled = lowered.compile()
    t3 = time.perf_counter()
    return {"scene": size, "batching": b, "options": options, "trace_s": t1 - t0,
            "lower_s": t2 - t1, "compile_s": t3 - t2, **kernels(compiled.as_text()),
            "load": os.getloadavg()[0]}


def entry_calls(hlo: str) -> list[tuple[str, str, str]]:
    """``(name, "fusion" or "copy", JAX op name)`` of every kernel the entry computation of a
    compiled program's text calls, outside every loop: the set-up before the scan, the
    finalisation after it, and what XLA's loop-invariant code motion hoisted out of it."""
    entry = re.search(r"^ENTRY .*?^}", hlo, re.M | re.S)
    out = []
    for line in (entry.group(0) if entry else "").splitlines():
        m = re.match(r"\s*%(\S+) = \S+ (fusion|copy)\(", line)
        if m:
            op = re.search(r'op_name="[^"]*?/([^"]*)"', line)
            out.append((m.group(1), m.group(2), op.group(1) if op else ""))
    return out


def kernels(hlo: str) -> dict:
    """The fused computations of a compiled program's text (each is one loop, a kernel that
    XLA:CPU emits and compiles), and how many of them run outside every loop
    (:func:`entry_calls`)."""
    outside = sum(kind == "fusion" for _, kind, _ in entry_calls(hlo))
    return {"kernels": len(re.findall(r"^%?fused\S* ", hlo, re.M)), "outside": outside}


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["paper"], help="N:M or paper")
    ap.add_argument("--batching", nargs="+", default=["auto"],
                    choices=["auto", "minor_axis", "per_variant"])
    ap.add_argument("--options", nargs="+", default=["default"], choices=sorted(OPTIONS))
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args(argv)
    os.environ["SWARM_JAX_COMPILATION_CACHE"] = ""  # compile every program
    import jax

    jax.config.update("jax_enable_compilation_cache", False)
    _PROJECT.update(_project_options())
    rows = []
    for options in args.options:
        for size in args.sizes:
            for batching in args.batching:
                r = time_compile(size, batching, options, args.steps)
                rows.append(r)
                print(f"{r['scene']:>7} {r['batching']:>11} options={r['options']:<7} "
                      f"trace {r['trace_s']:5.2f} s  lower {r['lower_s']:5.2f} s  "
                      f"compile {r['compile_s']:6.2f} s  {r['kernels']:4d} kernels "
                      f"({r['outside']} outside the loops)  "
                      f"(load {r['load']:.1f})", flush=True)
    return rows


if __name__ == "__main__":
    main()
