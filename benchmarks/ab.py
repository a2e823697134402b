"""Side-by-side throughput of the core case under two revisions of ``swarm_jax``, in one process.

    python -m benchmarks.ab --base HEAD~3 [--target WORKTREE] [--devices 1] [--rounds 10]

The run-to-run spread on a shared machine (about 20 % here) is larger than the effects worth
measuring, so the two programs are compiled in the same process and their calls alternate,
``base, target, base, target, ...``: slow phases of the machine hit both. The base revision is
extracted with ``git archive`` into a temporary directory and imported first; its compiled
program is kept, the ``swarm_jax`` modules are dropped, and the target (default: this working
tree) is imported and compiled. Prints the median swarm-steps/s of each and their ratio, and
the ratio of their fastest calls (the robust figure while other work shares the machine).

``--params`` sets parameters of the target run only (e.g. ``sim.v_max=6 sim.u_max=2``), to
measure the cost of an option with one revision (``--base`` omitted: the same tree twice).
``--horizon-data``: the target's program takes the horizon as data (``make_rollout``'s
``n_steps``, as ``simulate`` and a study's chunks run it); with ``--base`` omitted, the horizon
in the program against the horizon as data, and the script checks that both give every
variant the same bits (``np.array_equal``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import ROOT, configure_jax, extract_revision


def _import_tree(path: Path):
    for name in [m for m in sys.modules if m == "swarm_jax" or m.startswith("swarm_jax.")]:
        del sys.modules[name]
    sys.path.insert(0, str(path))
    try:
        import swarm_jax  # noqa: F401
        from swarm_jax import params as P
        from swarm_jax import rollout as R
    finally:
        sys.path.remove(str(path))
    return P, R


#: The reading the benchmark figures use (the switches of ``swarm_jax.params.ModelOptions``),
#: spelled out so that revisions with other defaults run the same model.
READING = {"obstacle_sum": "sum", "rotation_gain_force": "sum_sensed",
           "rotation_gain_norm": "sum_of_norms", "link_kd": "zero_at_r0"}


def _compile(path: Path, case: dict, overrides: dict, horizon_data: bool = False):
    import jax

    P, R = _import_tree(path)
    from benchmarks.common import inputs
    from benchmarks.jax_bench import _shard

    params, scn = inputs(case["n_robots"], case["n_obstacles"], case["batch"], "float32")
    # Table I gains without limits (whatever the tree's defaults), then the target's overrides
    params = P.replace_flat(params, **{"sim.v_max": float("inf"), "sim.u_max": float("inf")})
    if overrides:
        params = P.replace_flat(params, **overrides)
    params = jax.tree_util.tree_map(lambda x: jax.numpy.broadcast_to(x, (case["batch"],)),
                                    P.as_arrays(params, scn.robot_x.dtype))
    params, scn = _shard(params, case["batch"]), _shard(scn, case["batch"])
    sim = P.SimOptions(n_steps=case["n_steps"], metric_every=10)
    if horizon_data:  # the program of sim.program(), the number of steps passed in
        rollout = R.make_rollout(P.ModelOptions(**READING), sim.program())
        fn = R.jit(lambda p, s, n: rollout(p, s, None, n))
        args = (params, scn, sim.horizon())
    else:
        fn, args = R.jit(R.make_rollout(P.ModelOptions(**READING), sim)), (params, scn)
    compiled = fn.lower(*args).compile()
    jax.block_until_ready(compiled(*args))
    return lambda: jax.block_until_ready(compiled(*args))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", help="git revision, or directory holding swarm_jax/, of the base "
                    "(default: this tree)")
    ap.add_argument("--target", type=Path, default=ROOT, help="tree of the target")
    ap.add_argument("--devices", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--params", nargs="*", default=[], help="NAME=VALUE for the target only")
    ap.add_argument("--horizon-data", action="store_true",
                    help="the target takes the horizon as data (make_rollout's n_steps)")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    configure_jax(a.devices)
    case = {"n_robots": 4, "n_obstacles": 10, "batch": a.batch, "n_steps": a.steps}
    overrides = {k: float(v) for k, v in (p.split("=", 1) for p in a.params)}
    with tempfile.TemporaryDirectory() as tmp:
        base_tree = a.target
        if a.base and Path(a.base, "swarm_jax").is_dir():
            base_tree = Path(a.base)
        elif a.base:
            base_tree = extract_revision(a.base, Path(tmp))
        runs = {"base": _compile(base_tree, case, {}),
                "target": _compile(a.target, case, overrides, a.horizon_data)}
    if a.horizon_data and not a.base and not overrides:
        import jax
        import numpy as np

        outs = [jax.tree_util.tree_leaves(run()) for run in runs.values()]
        same = all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
                   for x, y in zip(*outs, strict=True))
        print(f"the horizon in the program and as data: "
              f"{'the same bits' if same else 'OTHER BITS'} for every variant and metric")
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(a.rounds):
        for k, run in runs.items():
            t0 = time.perf_counter()
            run()
            times[k].append(time.perf_counter() - t0)
    steps = case["batch"] * case["n_steps"]
    res = {k: steps / statistics.median(v) for k, v in times.items()}
    # the fastest call of each: the closest to the machine's uncontended speed when other work
    # shares it (the median then measures the load as much as the program)
    best = {k: steps / min(v) for k, v in times.items()}
    out = {"case": case, "devices": a.devices, "rounds": a.rounds, "base": a.base or "this tree",
           "target_params": overrides, "swarm_steps_per_second": res,
           "ratio_target_over_base": res["target"] / res["base"],
           "swarm_steps_per_second_best": best,
           "ratio_target_over_base_best": best["target"] / best["base"],
           "load_average": os.getloadavg(), "times_s": times}
    print(f"base ({out['base']}): {res['base']:.3e} swarm-steps/s, target "
          f"({a.target}{' ' + str(overrides) if overrides else ''}): {res['target']:.3e}; "
          f"target/base = {out['ratio_target_over_base']:.3f} (median of {a.rounds} "
          f"alternating calls each; fastest calls: {out['ratio_target_over_base_best']:.3f}; "
          f"load average {os.getloadavg()[0]:.1f})")
    if a.out:
        a.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
