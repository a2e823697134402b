"""The plain reference step, and the simulator measured against it side by side.

    python -m benchmarks.plain_step [--batch 4096] [--steps 2000] [--rounds 5] [--devices 1]

What a competent JAX user would write first for the same physics: a structure of arrays
(``px, py, vx, vy`` each ``(n, B)``, the variants on the minor axis), every pair sum a dense
broadcast over ``(n, m, B)`` or ``(n, n, B)`` reduced with ``sum``, semi-implicit Euler under the
hard limits, ``lax.fori_loop`` over the steps, no metrics, no padding, no ordering of the sums.
It implements the project's default reading (:data:`swarm_jax.params.DEFAULT_MODEL`: the
obstacle term of eq. 11 the mean over the robots, the rotational gain of eq. 19 per obstacle
with ``||F_t + F_op||``, ``k_d = -k_1j / r0``) with the force laws of :mod:`swarm_jax.fields`.

The script first checks the physics: in float64, 50 steps of the reference and of
``simulate`` from the same start agree to 1e-9 (a discontinuity of the field crossed by a
last-bit difference could break that; it is reported, not hidden). Then, in float32, both are
compiled in this process and called alternately (``reference, simulate, reference, ...``), so
that slow phases of a shared machine hit both; it prints each one's median swarm-steps/s, the
ratio, and the ratio of the fastest calls. ``simulate`` computes its metrics too
(``metric_every = 10``), the reference none.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from benchmarks.common import configure_jax


def reference_step(g, sim, w, dtype, unrolled: bool = False):
    """``step(i, (px, py, vx, vy)) -> (px, py, vx, vy)``: one semi-implicit Euler step of eq. (1)
    under eq. (8), each array ``(n, B)``; ``g``/``sim`` leaves ``(B,)``; ``w`` the scenario's
    leaves in the minor layout (``ox (m, B)``, ``tx (B,)``, masks). ``unrolled``: the pair
    sums as Python loops of ``(n, B)`` terms instead of ``(n, m, B)`` broadcasts."""
    import jax.numpy as jnp

    from swarm_jax import fields as F
    from swarm_jax.params import DEFAULT_MODEL

    kd = F.link_kd(g, DEFAULT_MODEL)
    n = w["rmask"].shape[0]
    eye = jnp.eye(n, dtype=bool)[:, :, None]
    me = jnp.arange(n)[:, None]
    rmask = w["rmask"] if unrolled else w["rmask"][:, None]
    count = jnp.maximum(w["rmask"].sum(0), 1).astype(dtype)

    def clip(x, y, limit):
        r = jnp.sqrt(x * x + y * y)
        s = jnp.where(r > limit, limit / jnp.where(r > limit, r, 1.0), 1.0)
        return x * s, y * s

    def obstacle(ox, oy, ovx, ovy, omask, c_or, px, py, vx, vy, ftx, fty):
        d, inv, nx, ny = F.unit(px - ox, py - oy)
        c = F.sensed(d, g) & rmask & omask
        mag = jnp.where(c, F.repulsive_magnitude(d, inv, g), 0.0)
        fx, fy = mag * nx, mag * ny
        norx, nory = F.rotation_direction(nx, ny, c_or)
        dot = ftx * norx + fty * nory
        wg = jnp.where(c, F.rotational_gain(dot, F.safe_norm(ftx + fx, fty + fy), g), 0.0)
        damp = jnp.where(c, g.k_ov, 0.0)
        return fx + wg * norx + damp * (vx - ovx), fy + wg * nory + damp * (vy - ovy)

    def link(pxj, pyj, vxj, vyj, mj, px, py, vx, vy):
        d, inv, nx, ny = F.unit(px - pxj, py - pyj)
        c = F.linked(d, g) & rmask & mj
        mag = jnp.where(c, F.link_magnitude(d, inv, kd, g), 0.0)
        kv = jnp.where(c, g.k_jv, 0.0)
        return mag * nx - kv * (vx - vxj), mag * ny - kv * (vy - vyj)

    def step(i, s):
        px, py, vx, vy = s
        t = i.astype(dtype) * sim.dt
        ox, oy = w["ox"] + w["ovx"] * t, w["oy"] + w["ovy"] * t
        tx, ty = w["tx"] + w["tvx"] * t, w["ty"] + w["tvy"] * t
        ftx, fty = F.target_attraction(px - tx, py - ty, g)
        dvx, dvy = F.target_damping(vx - w["tvx"], vy - w["tvy"], g)
        if unrolled:  # one (n, B) term per obstacle and per robot, summed in a Python loop
            fox = foy = flx = fly = 0.0
            for j in range(w["ox"].shape[0]):
                fx, fy = obstacle(ox[j], oy[j], w["ovx"][j], w["ovy"][j], w["omask"][j],
                                  w["c_or"][j], px, py, vx, vy, ftx, fty)
                fox, foy = fox + fx, foy + fy
            for j in range(n):
                fx, fy = link(px[j], py[j], vx[j], vy[j], w["rmask"][j] & (me != j),
                              px, py, vx, vy)
                flx, fly = flx + fx, fly + fy
            fox = fox.sum(0) / count
            foy = foy.sum(0) / count
        else:  # pairs (n, m, B) and (n, n, B) broadcast, reduced with sum
            fx, fy = obstacle(ox[None], oy[None], w["ovx"][None], w["ovy"][None],
                              w["omask"][None], w["c_or"][None], px[:, None], py[:, None],
                              vx[:, None], vy[:, None], ftx[:, None], fty[:, None])
            fox, foy = fx.sum((0, 1)) / count, fy.sum((0, 1)) / count  # shared: the mean
            fx, fy = link(px[None], py[None], vx[None], vy[None], w["rmask"][None] & ~eye,
                          px[:, None], py[:, None], vx[:, None], vy[:, None])
            flx, fly = fx.sum(1), fy.sum(1)
        ux = jnp.where(w["rmask"], ftx + dvx + fox + flx, 0.0)
        uy = jnp.where(w["rmask"], fty + dvy + foy + fly, 0.0)
        ux, uy = clip(ux, uy, sim.u_max)
        vx, vy = clip(vx + ux * sim.dt, vy + uy * sim.dt, sim.v_max)
        return px + vx * sim.dt, py + vy * sim.dt, vx, vy

    return step


def make_reference(n_steps: int, unrolled: bool = False):
    """``run(params, scn) -> (px, py)`` after ``n_steps``, batch-major ``(B, n)`` in and out."""
    import jax
    import jax.numpy as jnp
    from jax import lax

    def run(params, scn):
        dtype = scn.robot_x.dtype
        T = jnp.transpose
        w = {"ox": T(scn.obstacle_x), "oy": T(scn.obstacle_y), "ovx": T(scn.obstacle_vx),
             "ovy": T(scn.obstacle_vy), "omask": T(scn.obstacle_mask) > 0,
             "c_or": T(scn.rotation_dir), "tx": scn.target_x, "ty": scn.target_y,
             "tvx": scn.target_vx, "tvy": scn.target_vy, "rmask": T(scn.robot_mask) > 0}
        z = jnp.zeros_like(w["rmask"], dtype)
        s = (T(scn.robot_x), T(scn.robot_y), z, z)
        step = reference_step(params.gains, params.sim, w, dtype, unrolled)
        px, py, _, _ = lax.fori_loop(0, n_steps, step, s)
        return T(px), T(py)

    return jax.jit(run)


def _simulate_fn(n_steps: int, record: bool):
    from swarm_jax.params import SimOptions
    from swarm_jax.rollout import simulate

    sim = SimOptions(n_steps=n_steps, record_every=n_steps if record else 0, neighbours="dense")
    return lambda params, scn: simulate(params, scn, sim=sim)


def check_physics(n_steps: int = 50, batch: int = 64, unrolled: bool = False) -> float:
    """Largest |difference| of the final positions, reference vs ``simulate``, in float64."""
    import jax
    import numpy as np

    from benchmarks.common import inputs

    with jax.enable_x64(True):
        params, scn = inputs(4, 10, batch, "float64")
        px, py = make_reference(n_steps, unrolled)(params, scn)
        _, traj = _simulate_fn(n_steps, record=True)(params, scn)
        return float(max(np.abs(np.asarray(px) - np.asarray(traj.px[:, -1])).max(),
                         np.abs(np.asarray(py) - np.asarray(traj.py[:, -1])).max()))


def side_by_side(batch: int, n_steps: int, rounds: int) -> dict:
    import jax

    from benchmarks.common import inputs

    params, scn = inputs(4, 10, batch, "float32")
    fns = {"broadcast": make_reference(n_steps), "unrolled": make_reference(n_steps, True),
           "simulate": _simulate_fn(n_steps, record=False)}
    first = {}
    for name, fn in fns.items():
        t0 = time.perf_counter()
        jax.block_until_ready(fn(params, scn))
        first[name] = time.perf_counter() - t0
    times = {k: [] for k in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn(params, scn))
            times[name].append(time.perf_counter() - t0)
    work = batch * n_steps
    return {"median": {k: work / statistics.median(v) for k, v in times.items()},
            "best": {k: work / min(v) for k, v in times.items()}, "first_call_s": first}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--devices", type=int, default=1)
    a = ap.parse_args(argv)
    configure_jax(a.devices)
    import os

    import jax

    errs = {u: check_physics(unrolled=u) for u in (False, True)}
    for u, err in errs.items():
        print(f"physics ({'unrolled' if u else 'broadcast'}): 50 steps, 64 variants, float64: "
              f"max |reference - simulate| = {err:.2e} ({'agree' if err < 1e-9 else 'DIFFER'}"
              " to 1e-9)")
    r = side_by_side(a.batch, a.steps, a.rounds)
    print(f"core case: N=4, M=10, {a.batch} variants x {a.steps} steps, float32, "
          f"{len(jax.devices())} device(s), {a.rounds} alternating rounds, load at the end "
          f"{os.getloadavg()[0]:.1f}")
    for k in r["median"]:
        print(f"  {k:9s}  median {r['median'][k]:.3g}  best {r['best'][k]:.3g} swarm-steps/s"
              f"  (first call {r['first_call_s'][k]:.1f} s)")
    for k in ("broadcast", "unrolled"):
        print(f"  simulate / {k} reference: {r['median']['simulate'] / r['median'][k]:.2f}x "
              f"(median), {r['best']['simulate'] / r['best'][k]:.2f}x (fastest calls)")
    return 0 if max(errs.values()) < 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
