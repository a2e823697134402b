"""RK4 against semi-implicit Euler on the neighbour lists (``sim.neighbours="cells"``).

    python -m benchmarks.rk4_lists [--size 64:1024] [--batch 4] [--steps 20] [--repeats 3]
        [--unrolled] [--out benchmarks/results/rk4_lists.json]

The scene is :func:`benchmarks.neighbours.scene` (``N`` lattice robots crossing ``M`` uniform
obstacle points, one scene per variant). For each integrator it compiles the rollout
(:func:`swarm_jax.rollout.make_rollout`, what ``simulate`` and the sweeps run), times it
(best of ``--repeats`` calls after a warm-up) and prints the wall time per step, the ratio
RK4 / Euler (RK4 evaluates the field four times: about 4x is its price), the overflow bits
and how many times the lists were rebuilt. The rebuilds are counted by a scan of the
functional step (:func:`swarm_jax.make_step`, the same pair path) over the same steps, which
compares each variant's build time before and after every step: the rollout does not report
them. ``--unrolled`` also times RK4 with its four stages traced one after the other, as the
neighbour path ran it before its stages became a loop (the cost that loop removes). The
machine's load average is printed at the start and the end: on a shared machine the
absolute times move with it, the ratio much less.
"""

from __future__ import annotations

import argparse
import os

from benchmarks.common import RESULTS, configure_jax, machine, time_rollout, write_json


def unrolled_lists():
    """The neighbour path with RK4's four stages unrolled (``dynamics.rk4``), each stage
    state flagged after the step: the formulation before :func:`swarm_jax.dynamics.rk4_looped`."""
    from swarm_jax import neighbours as N
    from swarm_jax import paths
    from swarm_jax.controller import apply

    class Unrolled(paths.Lists):
        def advance(self, k, i, t, near):
            stages = []

            def accel(kk, tt):
                stages.append((kk, tt))
                w = paths.world_at(self.w0, tt)
                return apply(self.controller, kk, w, self.p, self.own, self.model,
                             N.obstacle_slots(near, tt), N.robot_slots(near, kk, w))

            k_new = self.integrate(accel, k, t, self.p.sim, self.sat)
            for kk, tt in stages[1:]:
                near = N.flag_stage(near, kk, self.w0, tt, self.skin)
            return k_new, near

    return Unrolled


def count_rebuilds(sim, params, scn) -> list[int]:
    """Per variant: how many times the functional step rebuilt the lists in ``sim.n_steps``
    steps from ``init`` (a rebuild moves the lists' build time to the step's time)."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax import lax

    import swarm_jax as sj

    step = sj.make_step(sim=sim)

    def run(params, scn):
        def body(carry, _):
            state, count = carry
            new = step(state, params, scn)
            rebuilt = new.near.lists.built_t != state.near.lists.built_t
            return (new, count + rebuilt.astype(jnp.int32)), None

        state = sj.init(scn, params, sim)
        count = jnp.zeros(state.near.overflow.shape, jnp.int32)
        return lax.scan(body, (state, count), None, length=sim.n_steps)[0][1]

    return np.asarray(jax.jit(run)(params, scn)).tolist()


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="64:1024", help="N:M, robots and obstacle points")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--unrolled", action="store_true",
                    help="also time RK4 with its stages unrolled (the formulation before)")
    ap.add_argument("--out", default=str(RESULTS / "rk4_lists.json"))
    args = ap.parse_args(argv)
    n, m = (int(v) for v in args.size.split(":"))
    configure_jax(1)

    from benchmarks.neighbours import _params, scene
    from swarm_jax import neighbours as N
    from swarm_jax import paths
    from swarm_jax.params import DEFAULT_MODEL, SimOptions

    print(f"load average at start: {os.getloadavg()}")
    params, scn = _params(args.batch), scene(n, m, args.batch)
    report = {"machine": machine(), "n_robots": n, "n_obstacles": m, "batch": args.batch,
              "n_steps": args.steps, "load_at_start": os.getloadavg(), "rows": {}}
    cases = [("semi_implicit_euler", None), ("rk4", None)]
    if args.unrolled:
        cases.append(("rk4", "unrolled"))
    for integrator, variant in cases:
        sim = N.resolve(SimOptions(n_steps=args.steps, neighbours="cells",
                                   integrator=integrator), scn, params)
        name = integrator if variant is None else f"{integrator} ({variant})"
        saved = paths.PATHS["cells"]
        if variant == "unrolled":
            paths.PATHS["cells"] = unrolled_lists()
        try:
            rec = time_rollout(DEFAULT_MODEL, sim, params, scn, args.repeats)
        finally:
            paths.PATHS["cells"] = saved
        rec["rebuilds"] = count_rebuilds(sim, params, scn) if variant is None else None
        rec["capacities"] = N.describe(sim)
        report["rows"][name] = rec
        print(f"{name:>22}: {rec['per_step_ms']:8.2f} ms/step (best of "
              f"{[round(r, 3) for r in rec['runs_s']]} s for {args.steps} steps), compile "
              f"{rec['compile_s']:.1f} s, rebuilds {rec['rebuilds']}, overflow "
              f"{rec['overflow']}", flush=True)
    euler = report["rows"]["semi_implicit_euler"]["best_s"]
    for name, rec in report["rows"].items():
        if name != "semi_implicit_euler":
            rec["ratio_to_euler"] = rec["best_s"] / euler
            print(f"{name} / Euler: {rec['ratio_to_euler']:.2f}x")
    report["load_at_end"] = os.getloadavg()
    print(f"capacities: {report['rows']['rk4']['capacities']}")
    print(f"load average at end: {os.getloadavg()} ({os.cpu_count()} CPUs)")
    write_json(__import__("pathlib").Path(args.out), report)
    return report


if __name__ == "__main__":
    main()
