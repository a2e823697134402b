"""``jax_md.partition.neighbor_list`` beside the grid of :mod:`swarm_jax.neighbours`, one run.

    pip install --no-deps jax-md jraph e3nn-jax ml_collections einops frozendict  # if missing
    python -m benchmarks.jax_md_partition [--sizes 64:1024,256:4096,1024:16384] [--batch 32]
        [--repeats 5] [--out benchmarks/results/jax_md_partition.json]

(``jax-md`` is a benchmark-only dependency; ``--no-deps`` keeps its heavy optional
dependencies, which ``jax_md.partition`` does not use, out of the environment.)

The scenes are those of ``benchmarks/neighbours.py`` (``N`` lattice robots among ``M``
uniform obstacle points, one per 40 x 40, every variant its own scene). Both libraries build
the same two lists per variant: the robots within ``r_alpha + skin`` of each robot and the
obstacles within ``r_beta + skin`` of each robot (Table I: ``r_alpha = 20.24``,
``r_beta = 30``, skin 6, rebuilt when a robot moved ``skin / 2``).

* grid: :func:`swarm_jax.neighbours.init` (obstacles binned, then both lists), ``refresh``
  (rebinning the robots and rebuilding both lists against the obstacles binned once), batch on
  the minor axis ``(K, n, B)``; capacities from :func:`swarm_jax.neighbours.capacities_for`.
* jax_md: ``neighbor_list(space.free() displacement, box, r_cutoff, dr_threshold=skin,
  format=Dense)``, ``vmap``-ed over the batch (batch-major ``(B, n, K)``), the box the scenes'
  extent plus a margin (positions shifted into it). Robot-robot: the robots alone,
  ``capacity_multiplier=2`` (the grid's robot margin). Robot-obstacle: jax_md lists one set of
  particles, so robots and obstacles together (``N + M`` particles) with a
  ``custom_mask_function`` that keeps robot rows' obstacle entries only,
  ``capacity_multiplier=1.25`` (the grid's obstacle margin). List capacities: the grid's, for
  both libraries (jax_md's own allocation sizes them from the start, where the robots see few
  obstacles; it is recorded as ``own_allocation``); jax_md's cell capacity: the largest any
  scene of the batch needs at allocation (``allocate`` is host-side and per scene).

Timed (median of ``--repeats`` calls of each compiled program after a warm-up): *build*
(both lists from scratch; jax_md: an update whose reference positions are far, which forces
the rebuild), *update, rebuild needed* (the robots moved more than ``skin / 2``), *update, no
rebuild needed* (the robots moved less: the grid skips the rebuild under ``lax.cond``; under
``vmap`` jax_md's ``lax.cond`` on a batched predicate becomes a select, so it rebuilds anyway),
*build, one scene* (jax_md alone, no ``vmap``: a batch of 32 costs 32 times this?),
*force* (the control law of eq. (8), :func:`swarm_jax.controller.control_input`, over each
library's lists; jax_md's lists gathered into the same slots, per variant under ``vmap``).
Also: compile times, list entries (capacity x rows x batch, plus jax_md's cell buffers), XLA's
temporaries of the build, and overflow flags with the capacities sized from the scene and with
the robot capacity cut to 2 (must be flagged).
"""

from __future__ import annotations

import argparse
import os
import time

from benchmarks.common import RESULTS, configure_jax, machine, median_time, peak_rss_mib, write_json

SKIN = 6.0
MARGIN = 200.0  # around the scenes' extent, so that no robot leaves jax_md's box in the test


def _compile(fn, *args):
    t0 = time.perf_counter()
    c = fn.lower(*args).compile()
    return c, time.perf_counter() - t0


def _temp_mib(compiled) -> float:
    try:
        return compiled.memory_analysis().temp_size_in_bytes / 2**20
    except Exception:  # noqa: BLE001 - not every backend reports it
        return float("nan")


def _time(compiled, *args, repeats):
    import jax

    jax.block_until_ready(compiled(*args))  # warm-up
    med, _ = median_time(lambda: jax.block_until_ready(compiled(*args)), repeats)
    return med


def states(scn, seed: int = 0):
    """Robots at the start (``k0``), moved by less than ``skin / 2`` (``k_small``) and by more
    (``k_big``): robots-first ``(n, B)`` Kinematics."""
    import jax.numpy as jnp
    import numpy as np
    from jax import lax

    from swarm_jax.controller import Kinematics
    from swarm_jax.swarm import minor

    rng = np.random.default_rng(seed)
    px, py = minor(scn.robot_x), minor(scn.robot_y)
    v = lax.complex(*(jnp.asarray(rng.normal(size=px.shape), px.dtype) for _ in range(2)))
    ang = jnp.asarray(rng.uniform(0, 2 * np.pi, px.shape), px.dtype)

    def moved(r):
        return Kinematics(lax.complex(px + r * jnp.cos(ang), py + r * jnp.sin(ang)), v)

    return moved(0.0), moved(0.4 * SKIN / 2), moved(1.6 * SKIN / 2)


# ------------------------------------------------------------------------------------------
# The grid (swarm_jax.neighbours)


def grid_case(scn, params, model, caps, repeats):
    import jax
    import numpy as np

    from swarm_jax import neighbours as N
    from swarm_jax.controller import control_input
    from swarm_jax.swarm import world

    w0 = world(scn)
    k0, k_small, k_big = states(scn)
    zero = np.float32(0.0)
    build = jax.jit(lambda k, w, p: N.init(k, w, p, caps, SKIN))
    update = jax.jit(lambda near, k, w, p: N.refresh(near, k, w, zero, p, caps, SKIN))

    def force(near, k, w, p):
        return control_input(k, w, p.gains, model, N.obstacle_slots(near, zero),
                             N.robot_slots(near, k, w))

    force = jax.jit(force)
    rec = {}
    cb, rec["compile_build_s"] = _compile(build, k0, w0, params)
    near0 = cb(k0, w0, params)
    cu, rec["compile_update_s"] = _compile(update, near0, k_big, w0, params)
    cf, rec["compile_force_s"] = _compile(force, near0, k0, w0, params)
    rec["build_s"] = _time(cb, k0, w0, params, repeats=repeats)
    rec["update_rebuild_s"] = _time(cu, near0, k_big, w0, params, repeats=repeats)
    rec["update_no_rebuild_s"] = _time(cu, near0, k_small, w0, params, repeats=repeats)
    rec["force_s"] = _time(cf, near0, k0, w0, params, repeats=repeats)
    rec["build_temp_mib"] = _temp_mib(cb)
    n, b = k0.p.shape
    rec["list_entries"] = (caps.obstacle_slots + caps.robot_slots) * n * b
    rec["capacity"] = {"obstacle": caps.obstacle_slots, "robot": caps.robot_slots}
    rec["overflowed_variants"] = int(np.count_nonzero(np.asarray(near0.overflow)))
    small = N.Capacities(caps.obstacle_candidates, caps.obstacle_slots, caps.robot_candidates, 2)
    bits = np.asarray(jax.jit(lambda k, w, p: N.init(k, w, p, small, SKIN).overflow)(
        k0, w0, params))
    rec["flagged_with_2_robot_slots"] = int(np.count_nonzero(bits & N.OVERFLOW["robot_slots"]))
    near_big = cu(near0, k_big, w0, params)
    rec["_forces"] = np.asarray(cf(near_big, k_big, w0, params))
    return rec


# ------------------------------------------------------------------------------------------
# jax_md.partition


def jax_md_case(scn, params, model, caps, repeats, r_alpha: float, r_beta: float):
    import jax
    import jax.numpy as jnp
    import numpy as np

    try:
        from jax_md import dataclasses as jdc
        from jax_md import partition, space
    except ImportError as e:
        raise SystemExit(f"jax_md is not installed ({e}): pip install --no-deps jax-md jraph "
                         "e3nn-jax ml_collections einops frozendict") from None

    from swarm_jax import neighbours as N
    from swarm_jax.controller import Kinematics, Slots, control_input
    from swarm_jax.pairwise import fold
    from swarm_jax.swarm import world

    k0, k_small, k_big = states(scn)
    b, n = scn.robot_x.shape
    m = scn.obstacle_x.shape[1]
    pts = np.concatenate([np.asarray(a).reshape(-1) for a in (
        scn.robot_x, scn.obstacle_x, scn.target_x)]), np.concatenate([
        np.asarray(a).reshape(-1) for a in (scn.robot_y, scn.obstacle_y, scn.target_y)])
    lo = np.array([pts[0].min(), pts[1].min()]) - MARGIN
    box = np.array([pts[0].max(), pts[1].max()]) + MARGIN - lo
    box = np.float32(box.max())  # a square box (jax_md's cells are its cell size squared)
    displacement, _ = space.free()

    def robots_xy(k):  # (n, B) complex -> (B, n, 2), shifted into the box
        return jnp.stack([k.px.T - lo[0], k.py.T - lo[1]], -1).astype(jnp.float32)

    obst_xy = jnp.stack([scn.obstacle_x - lo[0], scn.obstacle_y - lo[1]], -1)  # (B, m, 2)

    def ro_mask(idx):  # robots' rows keep obstacles only; obstacles' rows are emptied
        rows = jnp.arange(idx.shape[0])[:, None]
        return jnp.where((rows < n) & (idx >= n), idx, idx.shape[0])

    rr_fn = partition.neighbor_list(displacement, box, r_alpha, dr_threshold=SKIN,
                                    capacity_multiplier=2.0, format=partition.Dense)
    ro_fn = partition.neighbor_list(displacement, box, r_beta, dr_threshold=SKIN,
                                    capacity_multiplier=1.25, format=partition.Dense,
                                    custom_mask_function=ro_mask, mask_self=False)

    def templates(fn, xy_b, occ):
        """Allocate per scene (host side), keep the largest cell capacity, give the list the
        grid's capacity ``occ`` and far reference positions (which force the rebuild)."""
        lists = [fn.allocate(xy_b[i]) for i in range(xy_b.shape[0])]
        own = max(nb.max_occupancy for nb in lists)
        cc = max(nb.cell_list_capacity for nb in lists)
        t = lists[0]
        return jdc.replace(t, idx=jnp.full((t.idx.shape[0], occ), t.idx.shape[0], jnp.int32),
                           max_occupancy=occ, cell_list_capacity=cc,
                           reference_position=jnp.full_like(t.reference_position, 1e30)), own

    t0 = time.perf_counter()
    r0 = robots_xy(k0)
    both0 = jnp.concatenate([r0, obst_xy], 1)
    (rr_t, rr_own), (ro_t, ro_own) = (templates(rr_fn, r0, caps.robot_slots),
                                      templates(ro_fn, both0, caps.obstacle_slots))
    alloc_s = time.perf_counter() - t0

    def build(rxy, oxy, rr_t, ro_t):
        def one(r, o):
            return rr_fn.update(r, rr_t), ro_fn.update(jnp.concatenate([r, o]), ro_t)
        return jax.vmap(one)(rxy, oxy)

    def update(rxy, oxy, lists):
        def one(r, o, rr, ro):
            return rr_fn.update(r, rr), ro_fn.update(jnp.concatenate([r, o]), ro)
        return jax.vmap(one)(rxy, oxy, *lists)

    w0 = world(scn)

    def force(lists, k, w, p):
        """The control law over jax_md's lists, per variant (vmap), the grid's slot code."""
        rr, ro = lists

        def one(rr_idx, ro_idx, k, w, g):
            j = rr_idx.T  # (K, n), fill n
            filled = j < n
            jj = jnp.where(filled, j, 0)
            robots = Slots((jnp.where(filled, jj, -1), k.px[jj], k.py[jj], k.vx[jj], k.vy[jj],
                            filled & w.rmask[jj]), fold)
            o = ro_idx[:n].T  # (K, n), fill n + m
            filled = o < n + m
            oo = jnp.where(filled, o - n, 0)
            obstacles = Slots((w.ox[oo], w.oy[oo], w.ovx[oo], w.ovy[oo], filled & w.omask[oo],
                               jnp.where(filled, w.c_or[oo], 0.0)), fold, N.robot_sum_blocks)
            return control_input(k, w, g, model, obstacles, robots)

        kb = Kinematics(k.p.T, k.v.T)
        wb = jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, -1, 0), w)
        return jax.vmap(one, out_axes=1)(rr.idx, ro.idx, kb, wb, p.gains)

    build, update, force = jax.jit(build), jax.jit(update), jax.jit(force)
    rec = {"allocate_host_s": alloc_s}
    cb, rec["compile_build_s"] = _compile(build, r0, obst_xy, rr_t, ro_t)
    lists0 = cb(r0, obst_xy, rr_t, ro_t)
    rbig, rsmall = robots_xy(k_big), robots_xy(k_small)
    cu, rec["compile_update_s"] = _compile(update, rbig, obst_xy, lists0)
    cf, rec["compile_force_s"] = _compile(force, lists0, k0, w0, params)
    rec["build_s"] = _time(cb, r0, obst_xy, rr_t, ro_t, repeats=repeats)
    rec["update_rebuild_s"] = _time(cu, rbig, obst_xy, lists0, repeats=repeats)
    rec["update_no_rebuild_s"] = _time(cu, rsmall, obst_xy, lists0, repeats=repeats)
    rec["force_s"] = _time(cf, lists0, k0, w0, params, repeats=repeats)
    rec["build_temp_mib"] = _temp_mib(cb)
    # one scene alone, no vmap: is the cost jax_md's or vmap's (batch 32 = 32 x this?)
    one = jax.jit(lambda r, o: (rr_fn.update(r, rr_t), ro_fn.update(jnp.concatenate([r, o]),
                                                                     ro_t)))
    c1, _ = _compile(one, r0[0], obst_xy[0])
    rec["build_one_scene_s"] = _time(c1, r0[0], obst_xy[0], repeats=repeats)
    cells = int(box // (r_alpha + SKIN)) ** 2, int(box // (r_beta + SKIN)) ** 2
    rec["list_entries"] = (rr_t.max_occupancy * n + ro_t.max_occupancy * (n + m)) * b
    rec["cell_buffer_entries"] = (cells[0] * rr_t.cell_list_capacity
                                  + cells[1] * ro_t.cell_list_capacity) * b
    rec["capacity"] = {"obstacle": ro_t.max_occupancy, "robot": rr_t.max_occupancy,
                       "own_allocation": {"obstacle": ro_own, "robot": rr_own},
                       "cell_robot": rr_t.cell_list_capacity,
                       "cell_robot_obstacle": ro_t.cell_list_capacity,
                       "box": float(box), "cells": list(cells)}
    flagged = np.asarray(lists0[0].did_buffer_overflow | lists0[1].did_buffer_overflow)
    rec["overflowed_variants"] = int(np.count_nonzero(flagged))
    small = jdc.replace(rr_t, idx=rr_t.idx[:, :2], max_occupancy=2)
    flagged = np.asarray(jax.jit(build)(r0, obst_xy, small, ro_t)[0].did_buffer_overflow)
    rec["flagged_with_2_robot_slots"] = int(np.count_nonzero(flagged))
    lists_big = cu(rbig, obst_xy, lists0)
    rec["_forces"] = np.asarray(cf(lists_big, k_big, w0, params))
    return rec


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="64:1024,256:4096,1024:16384")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(RESULTS / "jax_md_partition.json"))
    args = ap.parse_args(argv)
    configure_jax(1)

    import numpy as np

    from benchmarks.neighbours import _params, scene
    from swarm_jax import neighbours as N
    from swarm_jax.params import DEFAULT_MODEL

    model = DEFAULT_MODEL
    report = {"machine": machine(), "batch": args.batch, "skin": SKIN, "rows": [],
              "load_at_start": os.getloadavg()}
    print(f"load average at start: {os.getloadavg()}")
    cols = ("build ms", "upd+rb ms", "upd ms", "force ms", "compile s", "entries", "temp MiB",
            "overflow")
    print(f"{'N':>5} {'M':>6} {'library':>7} " + " ".join(f"{c:>10}" for c in cols)
          + "  capacities")
    for size in args.sizes.split(","):
        n, m = (int(v) for v in size.split(":"))
        params, scn = _params(args.batch), scene(n, m, args.batch)
        caps = N.capacities_for(scn, params, SKIN)
        r_alpha = float(np.max(np.asarray(params.gains.r_alpha)))
        r_beta = float(np.max(np.asarray(params.gains.r_beta)))
        recs = {"grid": grid_case(scn, params, model, caps, args.repeats),
                "jax_md": jax_md_case(scn, params, model, caps, args.repeats, r_alpha,
                                          r_beta)}
        f_grid, f_md = recs["grid"].pop("_forces"), recs["jax_md"].pop("_forces")
        agree = float(np.max(np.abs(f_grid - f_md)) / max(np.max(np.abs(f_grid)), 1e-30))
        for lib, rec in recs.items():
            rec.update(n_robots=n, n_obstacles=m, library=lib,
                       force_max_rel_difference_grid_vs_jax_md=agree)
            report["rows"].append(rec)
            compile_s = rec["compile_build_s"] + rec["compile_update_s"] + rec["compile_force_s"]
            vals = (1e3 * rec["build_s"], 1e3 * rec["update_rebuild_s"],
                    1e3 * rec["update_no_rebuild_s"], 1e3 * rec["force_s"])
            print(f"{n:>5} {m:>6} {lib:>7} " + " ".join(f"{v:>10.2f}" for v in vals)
                  + f" {compile_s:>10.1f} {rec['list_entries']:>10.3g}"
                  f" {rec['build_temp_mib']:>10.1f}"
                  f" {rec['overflowed_variants']:>4}/{rec['flagged_with_2_robot_slots']:<5}"
                  f"  {rec['capacity']}", flush=True)
        print(f"      forces over the two lists (robots moved, lists updated): max relative "
              f"difference {agree:.1e}", flush=True)
    report["peak_rss_mib"] = peak_rss_mib()
    report["load_at_end"] = os.getloadavg()
    print(f"peak RSS {report['peak_rss_mib']:.0f} MiB; load average at end: {os.getloadavg()}")
    write_json(__import__("pathlib").Path(args.out), report)
    return report


if __name__ == "__main__":
    main()
