"""The neighbour path (``sim.neighbours="cells"``) beside the dense step, in one run.

    python -m benchmarks.neighbours [--sizes 16:256,64:1024,256:4096,1024:16384]
        [--batch 32] [--steps 200] [--dense-pair-budget 2e10] [--dense-max-pairs 1e9]
        [--repeats 3] [--integrator semi_implicit_euler|rk4]
        [--out benchmarks/results/neighbours.json]

A size ``N:M`` is ``N`` robots in a square lattice at ``r0`` pitch (20) among ``M`` obstacle
points spread uniformly at a fixed density (one per 40 x 40, so ``M = 16 N`` keeps the swarm's
share of the field; none within 30 of the lattice), the target across the field, so that the
swarm moves through the obstacles and the lists are rebuilt as it goes. Every variant of the
batch is its own scene (seed ``b``).

For each size and path it prints and writes: swarm-steps/s (median of ``--repeats`` calls of
the compiled program, after a warm-up), the compile time, the compiled program's memory (XLA's
``memory_analysis``: arguments, outputs, temporaries) and, for the cells path, the capacities
and whether any variant overflowed (a run that overflowed is reported, not silently timed). The
dense path runs ``--steps`` steps too, or fewer where that would evaluate more than
``--dense-pair-budget`` pairs per call (at least 10; its cost per step does not depend on the
state, but a call's fixed costs weigh more on fewer steps, which favours the cells path), and
is skipped where ``N (M + N) * batch`` exceeds ``--dense-max-pairs`` per step.

The core case (4 robots, 10 obstacles, ``sim.neighbours="auto"``) is run too: ``auto`` picks
the dense path there, so its program and throughput are the dense path's.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

from benchmarks.common import RESULTS, configure_jax, machine, median_time, peak_rss_mib, write_json

SPACING = 20.0  # the lattice pitch: r0 of Table I
AREA_PER_OBSTACLE = 40.0 * 40.0


def scene(n: int, m: int, batch: int, dtype="float32"):
    """``batch`` scenes of ``n`` lattice robots among ``m`` uniform obstacles (batch-major)."""
    import jax.numpy as jnp
    import numpy as np

    from swarm_jax import scenarios as S

    side = math.sqrt(m * AREA_PER_OBSTACLE)
    lattice = np.asarray(S.lattice(n, SPACING))
    half = (lattice.max(0) - lattice.min(0)) / 2 + 30.0
    centre = np.array([-side / 2 + half[0] + 20.0, 0.0])
    ox, oy = np.zeros((batch, m)), np.zeros((batch, m))
    for b in range(batch):
        rng = np.random.default_rng(b)
        pts = np.zeros((0, 2))
        while len(pts) < m:
            cand = rng.uniform(-side / 2, side / 2, (2 * m, 2))
            clear = np.any(np.abs(cand - centre) > half, axis=1)
            pts = np.concatenate([pts, cand[clear]])[:m]
        ox[b], oy[b] = pts.T
    f = lambda a: jnp.asarray(a, dtype)  # noqa: E731
    rx = np.broadcast_to(lattice[:, 0] + centre[0], (batch, n))
    ry = np.broadcast_to(lattice[:, 1] + centre[1], (batch, n))
    zeros_m, zeros_b = np.zeros((batch, m)), np.zeros(batch)
    return S.Scenario(
        robot_x=f(rx), robot_y=f(ry), robot_mask=jnp.ones((batch, n), bool),
        obstacle_x=f(ox), obstacle_y=f(oy), obstacle_vx=f(zeros_m), obstacle_vy=f(zeros_m),
        obstacle_mask=jnp.ones((batch, m), bool),
        rotation_dir=f(np.where(np.arange(batch)[:, None] % 2, 1.0, -1.0) * np.ones((1, m))),
        target_x=f(zeros_b + side / 2 + 100.0), target_y=f(zeros_b), target_vx=f(zeros_b),
        target_vy=f(zeros_b), is_trap=f(zeros_b))


def _params(batch: int, dtype="float32"):
    import jax
    import jax.numpy as jnp

    from swarm_jax.params import Params, as_arrays, replace_flat

    # Table I gains without actuator limits, every leaf batched as in a sweep
    p = replace_flat(as_arrays(Params(), jnp.dtype(dtype)),
                     **{"sim.v_max": float("inf"), "sim.u_max": float("inf")})
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,)), p)


def _memory(compiled) -> dict:
    try:
        ma = compiled.memory_analysis()
    except Exception:  # noqa: BLE001 - not every backend reports it
        return {}
    if ma is None:
        return {}
    mib = 1.0 / 2**20
    return {"argument_mib": ma.argument_size_in_bytes * mib,
            "output_mib": ma.output_size_in_bytes * mib,
            "temp_mib": ma.temp_size_in_bytes * mib}


def measure(model, sim, params, scn, repeats: int) -> dict:
    """Compile ``make_rollout(model, sim)`` for these inputs, time it, report its memory."""
    import jax

    from swarm_jax.rollout import jit, make_rollout

    cells = sim.neighbours == "cells"
    fn = jit(make_rollout(model, sim))
    t0 = time.perf_counter()
    compiled = fn.lower(params, scn).compile()
    compile_s = time.perf_counter() - t0
    out = jax.block_until_ready(compiled(params, scn))  # warm-up
    med, times = median_time(lambda: jax.block_until_ready(compiled(params, scn)), repeats)
    batch = scn.robot_x.shape[0]
    rec = {"path": sim.neighbours, "n_steps": sim.n_steps, "compile_s": compile_s,
           "run_s": med, "runs_s": times,
           "swarm_steps_per_s": batch * sim.n_steps / med, **_memory(compiled)}
    if cells:
        import numpy as np

        rec["capacities"] = dataclasses.asdict(sim.capacities)
        rec["overflowed_variants"] = int(np.count_nonzero(np.asarray(out.overflow)))
    return rec


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="16:256,64:1024,256:4096,1024:16384")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--dense-pair-budget", type=float, default=2e10)
    ap.add_argument("--dense-max-pairs", type=float, default=1e9)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--integrator", default="semi_implicit_euler",
                    help="sim.integrator of every run (rk4: its compile time)")
    ap.add_argument("--no-core", action="store_true", help="skip the core case")
    ap.add_argument("--out", default=str(RESULTS / "neighbours.json"))
    args = ap.parse_args(argv)
    configure_jax(1)

    from swarm_jax import neighbours as N
    from swarm_jax.params import DEFAULT_MODEL, SimOptions

    model = DEFAULT_MODEL
    sizes = [tuple(int(v) for v in s.split(":")) for s in args.sizes.split(",")]
    report = {"machine": machine(), "batch": args.batch, "rows": [],
              "load_at_start": os.getloadavg()}
    print(f"load average at start: {os.getloadavg()}")
    print(f"{'N':>5} {'M':>6} {'path':>6} {'steps':>5} {'swarm-steps/s':>14} {'compile s':>9} "
          f"{'temp MiB':>9} {'speed-up':>8}  capacities / overflow")
    if not args.no_core:
        params, scn = _params(args.batch), scene(4, 10, args.batch)
        chosen = N.mode(SimOptions(), 4, 10)
        # auto picks the dense path there: one program, the dense one (run once)
        for path in dict.fromkeys(("dense", chosen)):
            sim = SimOptions(n_steps=args.steps, neighbours=path, integrator=args.integrator)
            rec = {"n_robots": 4, "n_obstacles": 10, "case": "core", "auto_picks": chosen,
                   **measure(model, sim, params, scn, args.repeats)}
            report["rows"].append(rec)
            print(f"{4:>5} {10:>6} {path:>6} "
                  f"{sim.n_steps:>5} {rec['swarm_steps_per_s']:>14.3g} {rec['compile_s']:>9.1f} "
                  f"{rec.get('temp_mib', float('nan')):>9.1f} {'':>8}  auto -> {chosen}")
    for n, m in sizes:
        params, scn = _params(args.batch), scene(n, m, args.batch)
        cells = N.resolve(SimOptions(n_steps=args.steps, neighbours="cells",
                                     integrator=args.integrator), scn, params)
        rec_c = {"n_robots": n, "n_obstacles": m, **measure(model, cells, params, scn,
                                                          args.repeats)}
        rec_d = None
        if n * (m + n) * args.batch <= args.dense_max_pairs:
            per_step = n * (m + n) * args.batch
            steps = min(args.steps, max(10, int(args.dense_pair_budget / per_step) // 10 * 10))
            dense = SimOptions(n_steps=steps, neighbours="dense", integrator=args.integrator)
            rec_d = {"n_robots": n, "n_obstacles": m, **measure(model, dense, params, scn,
                                                              args.repeats)}
            report["rows"].append(rec_d)
            rec_c["speedup_vs_dense"] = rec_c["swarm_steps_per_s"] / rec_d["swarm_steps_per_s"]
        report["rows"].append(rec_c)
        for rec in filter(None, (rec_d, rec_c)):
            extra = ""
            if rec["path"] == "cells":
                c = rec["capacities"]
                extra = (f"obst {c['obstacle_candidates']}/{c['obstacle_slots']}, robots "
                         f"{c['robot_candidates']}/{c['robot_slots']}; overflowed "
                         f"{rec['overflowed_variants']}")
            sp = rec.get("speedup_vs_dense")
            print(f"{n:>5} {m:>6} {rec['path']:>6} {rec['n_steps']:>5} "
                  f"{rec['swarm_steps_per_s']:>14.3g} {rec['compile_s']:>9.1f} "
                  f"{rec.get('temp_mib', float('nan')):>9.1f} "
                  f"{(f'{sp:.1f}x' if sp else ''):>8}  {extra}", flush=True)
    report["peak_rss_mib"] = peak_rss_mib()
    report["load_at_end"] = os.getloadavg()
    print(f"peak RSS {report['peak_rss_mib']:.0f} MiB; load average at end: "
          f"{os.getloadavg()}")
    write_json(__import__("pathlib").Path(args.out), report)
    return report


if __name__ == "__main__":
    main()
