"""The same equations without JAX: a NumPy loop over scenarios, batched NumPy, batched PyTorch.

Reading: :data:`MODEL` (shared obstacle sum, per-obstacle rotational gain with the sum-of-norms
norm, ``k_d = -k_1j / r0``, ``+k_kv^o`` damping), semi-implicit Euler,
the optional limits of eq. (1), moving obstacles and target. The baselines compute the
trajectory only (no metrics); the JAX run they are compared with computes the metrics too.

One function, :func:`step`, serves all three: it is written against a small array namespace
(``xp``: NumPy or PyTorch) on batch-major arrays ``(*B, n)``, ``(*B, m)``, pairs ``(*B, n, m)``,
so the loop calls it with ``B = ()`` and the batched versions with ``B = (V,)``.
"""

from __future__ import annotations

import os
import time
from types import SimpleNamespace

import numpy as np

from swarm_jax.params import ModelOptions

#: The reading the baselines implement (and the JAX run they are checked against uses).
MODEL = ModelOptions(obstacle_sum="sum", rotation_gain_force="per_obstacle",
                     rotation_gain_norm="sum_of_norms", link_kd="zero_at_r0")

TINY = 1e-12

#: Final positions (scene units, ~100) must agree to this, per variant. The force field is
#: discontinuous (the c1/c2 switch of eq. 20 at ``F_top . n_or = 0``, the sensing edge
#: ``r_beta`` of eq. 12, the link edge ``r_alpha`` of eq. 22, the ``r_tau`` switch of eq. 10):
#: a last-bit difference in a sum's order can put a robot on the other side of one at some
#: step, and from there the two trajectories are different exact solutions (over 2000 steps
#: this happens to most variants). So the final positions are reported, and the check is the
#: step map along the whole run (:func:`shadow_check`): restarted from the simulator's state
#: every 10 steps, at least MIN_FRACTION of the (variant, segment) pairs must agree within the
#: float64 tolerance after 10 steps (measured: 98.7 %; the loop's scenarios 99.5 %; segments
#: where a robot chatters along the c1/c2 switch or passes close to an obstacle, where the
#: 1/d^3 repulsion amplifies any difference, make up the rest).
TOLERANCE = {"float64": 1e-6, "float32": 1e-2}
MIN_FRACTION = 0.95


def _np_ns():
    return SimpleNamespace(where=np.where, sqrt=np.sqrt, abs=np.abs,
                           sum=lambda x, axis: x.sum(axis=axis), eye=lambda n, like: np.eye(
                               n, dtype=bool), isfinite=np.isfinite)


def _torch_ns():
    import torch

    def where(c, a, b):
        return torch.where(c, a, b)

    return SimpleNamespace(where=where, sqrt=torch.sqrt, abs=torch.abs,
                           sum=lambda x, axis: x.sum(dim=axis),
                           eye=lambda n, like: torch.eye(n, dtype=torch.bool),
                           isfinite=torch.isfinite)


def _unit(xp, dx, dy):
    r2 = dx * dx + dy * dy
    ok = r2 > TINY
    inv = xp.where(ok, 1.0 / xp.sqrt(xp.where(ok, r2, 1.0)), 0.0)
    return r2 * inv, inv, dx * inv, dy * inv


def _norm(xp, x, y):
    r2 = x * x + y * y
    ok = r2 > TINY
    return xp.where(ok, xp.sqrt(xp.where(ok, r2, 1.0)), 0.0)


def _clip(xp, x, y, limit):
    n = _norm(xp, x, y)
    over = n > limit
    scale = xp.where(over, limit / xp.where(over, n, 1.0), 1.0)
    return x * scale, y * scale


def accel(xp, s, w, g, t):
    """``u_i`` of eq. (8) under :data:`MODEL`; ``s``: px, py, vx, vy ``(*B, n)``; ``w``: scenario;
    ``g``: gains (scalars or ``(*B, 1)``); ``t``: time (moving obstacles and target)."""
    e = lambda a: a[..., None]  # noqa: E731  (*B) -> (*B, 1)
    G1, G = _expand(g, 1), _expand(g, 2)  # gains against robot (*B, n) and pair arrays
    tx, ty = e(w.tx + w.tvx * t), e(w.ty + w.tvy * t)
    t1 = _expand(SimpleNamespace(t=t), 1).t
    ox, oy = w.ox + w.ovx * t1, w.oy + w.ovy * t1
    # target, eqs. (9)-(10)
    dx, dy = s.px - tx, s.py - ty
    d = _norm(xp, dx, dy)
    inside = d < G1.r_tau
    scale = xp.where(inside, G1.k_tp / G1.r_tau,
                     G1.k_tp * xp.where(~inside, 1.0 / xp.where(~inside, d, 1.0), 0.0))
    ftx, fty = -scale * dx, -scale * dy
    ux = ftx - G1.k_tv * (s.vx - e(w.tvx))
    uy = fty - G1.k_tv * (s.vy - e(w.tvy))
    # obstacles, eqs. (11)-(20): pairs (*B, n, m)
    d, inv, nx, ny = _unit(xp, s.px[..., :, None] - ox[..., None, :],
                           s.py[..., :, None] - oy[..., None, :])
    c = (d <= G.r_beta) & w.rmask[..., :, None] & w.omask[..., None, :]
    mag = (inv - 1.0 / G.r_beta) * G.k_op * inv * inv - G.k_od * (d - G.r_beta)
    mag = xp.where(c & (d > 0), mag, 0.0)
    cor = w.c_or[..., None, :]
    norx, nory = cor * ny, -cor * nx
    ftx_, fty_ = ftx[..., :, None], fty[..., :, None]
    dot = ftx_ * norx + fty_ * nory
    norm = _norm(xp, ftx_, fty_) + xp.abs(mag)
    wgain = xp.where(c, (1.0 + xp.where(dot > 0, G.c1, G.c2)) * norm, 0.0)
    damp = xp.where(c, G.k_ov, 0.0)
    fx = mag * nx + wgain * norx + damp * (s.vx[..., :, None] - w.ovx[..., None, :])
    fy = mag * ny + wgain * nory + damp * (s.vy[..., :, None] - w.ovy[..., None, :])
    ux = ux + e(xp.sum(xp.sum(fx, -1), -1))  # shared: every robot gets the swarm's sum
    uy = uy + e(xp.sum(xp.sum(fy, -1), -1))
    # links, eqs. (21)-(25): pairs (*B, n, n), k_d = -k_1j / r0
    n = s.px.shape[-1]
    d, inv, nx, ny = _unit(xp, s.px[..., :, None] - s.px[..., None, :],
                           s.py[..., :, None] - s.py[..., None, :])
    c = (d <= G.r_alpha) & ~xp.eye(n, s.px) & w.rmask[..., :, None] & w.rmask[..., None, :]
    kd = -G.k_1j / G.r0
    mag = xp.where(c & (d > 0), (G.k_1j * inv + kd) * G.k_1j * inv * inv
                   - G.k_2j * (d - G.r0), 0.0)
    damp = xp.where(c, G.k_jv, 0.0)
    ux = ux + xp.sum(mag * nx - damp * (s.vx[..., :, None] - s.vx[..., None, :]), -1)
    uy = uy + xp.sum(mag * ny - damp * (s.vy[..., :, None] - s.vy[..., None, :]), -1)
    ux, uy = xp.where(w.rmask, ux, 0.0), xp.where(w.rmask, uy, 0.0)
    return _clip(xp, ux, uy, G1.u_max)


def _expand(g, k: int):
    """Batched leaves ``(*B)`` get ``k`` trailing axes; scalars stay scalars."""
    out = {}
    for name, v in vars(g).items():
        if hasattr(v, "ndim") and v.ndim:
            for _ in range(k):
                v = v[..., None]
        out[name] = v
    return SimpleNamespace(**out)


def rollout(xp, s, w, g, n_steps: int, first_step: int = 0, full_state: bool = False):
    """Semi-implicit Euler, ``n_steps`` steps from state ``s`` at step ``first_step``; returns
    the final ``(px, py)`` (and ``(vx, vy)`` with ``full_state``)."""
    dt = g.dt
    g1 = _expand(g, 1)
    dt_e, vmax = g1.dt, g1.v_max
    px, py, vx, vy = s.px, s.py, s.vx, s.vy
    for i in range(n_steps):
        t = (first_step + i) * dt
        ux, uy = accel(xp, SimpleNamespace(px=px, py=py, vx=vx, vy=vy), w, g, t)
        vx, vy = _clip(xp, vx + ux * dt_e, vy + uy * dt_e, vmax)
        px, py = px + vx * dt_e, py + vy * dt_e
    return (px, py, vx, vy) if full_state else (px, py)


def _world(scn, to):
    """Scenario leaves as NumPy/PyTorch arrays (batch-major), ``to`` converts."""
    return SimpleNamespace(
        ox=to(scn.obstacle_x), oy=to(scn.obstacle_y), ovx=to(scn.obstacle_vx),
        ovy=to(scn.obstacle_vy), omask=to(scn.obstacle_mask), c_or=to(scn.rotation_dir),
        tx=to(scn.target_x), ty=to(scn.target_y), tvx=to(scn.target_vx),
        tvy=to(scn.target_vy), rmask=to(scn.robot_mask))


def _gains(params, to, index=None):
    """Gains and sim parameters; per variant ``(V,)`` arrays, or scalars of variant ``index``."""
    d = {}
    for grp in (params.gains, params.sim):
        for k, v in vars(grp).items():
            a = np.asarray(v)
            d[k] = float(a[index]) if index is not None else to(a)
    return SimpleNamespace(**d)


def run_numpy_loop(params, scn, n_steps: int, count: int):
    """The first ``count`` scenarios one after another; final ``(px, py)`` each ``(count, n)``."""
    xp = _np_ns()
    outs = []
    for v in range(count):
        one = lambda a, v=v: np.asarray(a)[v]  # noqa: E731
        w = _world(scn, one)
        g = _gains(params, None, v)
        n = w.rmask.shape[-1]
        s = SimpleNamespace(px=one(scn.robot_x), py=one(scn.robot_y), vx=np.zeros(n, w.ox.dtype),
                            vy=np.zeros(n, w.ox.dtype))
        outs.append(rollout(xp, s, w, g, n_steps))
    return np.stack([o[0] for o in outs]), np.stack([o[1] for o in outs])


def run_numpy_batched(params, scn, n_steps: int):
    xp = _np_ns()
    to = np.asarray
    w, g = _world(scn, to), _gains(params, to)
    z = np.zeros_like(to(scn.robot_x))
    return rollout(xp, SimpleNamespace(px=to(scn.robot_x), py=to(scn.robot_y), vx=z, vy=z),
                   w, g, n_steps)


def run_torch_batched(params, scn, n_steps: int):
    import torch

    xp = _torch_ns()
    to = lambda a: torch.from_numpy(np.array(a))  # noqa: E731
    w, g = _world(scn, to), _gains(params, to)
    z = torch.zeros_like(to(scn.robot_x))
    with torch.inference_mode():
        px, py = rollout(xp, SimpleNamespace(px=to(scn.robot_x), py=to(scn.robot_y), vx=z, vy=z),
                         w, g, n_steps)
    return px.numpy(), py.numpy()


def run_jax(params, scn, n_steps: int):
    """The simulator itself (metrics on), recording the final state; ``(px, py)``, compile s."""
    import jax

    from swarm_jax.params import SimOptions
    from swarm_jax.rollout import jit, make_rollout

    sim = SimOptions(n_steps=n_steps, metric_every=10, record_every=n_steps)
    fn = jit(make_rollout(MODEL, sim))
    t0 = time.perf_counter()
    compiled = fn.lower(params, scn).compile()
    compile_s = time.perf_counter() - t0

    def call():
        traj = compiled(params, scn).trajectory
        jax.block_until_ready(traj)
        return np.asarray(traj.px[..., -1, :]), np.asarray(traj.py[..., -1, :])

    return call, compile_s


def _best_torch_threads(params, scn) -> int:
    """PyTorch's intra-op threads (1 or all cores), whichever runs 5 steps faster; set it.

    On a loaded 2-core machine, two spinning OpenMP threads can be 100x slower than one.
    """
    import torch

    best, best_t = 1, float("inf")
    for th in sorted({1, os.cpu_count() or 1}):
        torch.set_num_threads(th)
        run_torch_batched(params, scn, 2)  # warm-up
        t0 = time.perf_counter()
        run_torch_batched(params, scn, 5)
        if time.perf_counter() - t0 < best_t:
            best, best_t = th, time.perf_counter() - t0
    torch.set_num_threads(best)
    return best


def shadow_check(params, scn, n_steps: int, every: int = 10, loop_count: int = 4) -> dict:
    """Step-map check along the whole run, free of the discontinuities' amplification.

    The simulator records its state every ``every`` steps; each baseline restarts from every
    recorded state (positions and velocities, at its time) and runs ``every`` steps; the
    result is compared with the next recorded state. Returns, per baseline, the worst and the
    99.9th-percentile position error over all segments and variants, and the fraction of
    (variant, segment) pairs within the float64 tolerance.
    """
    import torch

    from swarm_jax.params import SimOptions
    from swarm_jax.rollout import jit, make_rollout

    sim = SimOptions(n_steps=n_steps, metric_every=every, record_every=every)
    tr = jit(make_rollout(MODEL, sim))(params, scn).trajectory
    rec = [np.asarray(a) for a in (tr.px, tr.py, tr.vx, tr.vy)]  # (V, T, n)
    x0 = np.asarray(scn.robot_x)
    start = [np.concatenate([a0[:, None], a[:, :-1]], axis=1) for a0, a in
             zip((x0, np.asarray(scn.robot_y), np.zeros_like(x0), np.zeros_like(x0)), rec,
                 strict=True)]
    tnp = lambda a: np.asarray(a)  # noqa: E731
    ttorch = lambda a: torch.from_numpy(np.array(a))  # noqa: E731
    impls = {"numpy_batched": (_np_ns(), tnp), "torch_batched": (_torch_ns(), ttorch)}
    errs = {k: [] for k in ("numpy_loop", *impls)}
    for j in range(rec[0].shape[1]):
        for name, (xp, to) in impls.items():
            w, g = _world(scn, to), _gains(params, to)
            s0 = SimpleNamespace(**{k: to(a[:, j]) for k, a in
                                    zip(("px", "py", "vx", "vy"), start, strict=True)})
            with torch.inference_mode():
                px, py = rollout(xp, s0, w, g, every, first_step=j * every)
            errs[name].append(np.maximum(np.abs(np.asarray(px) - rec[0][:, j]),
                                         np.abs(np.asarray(py) - rec[1][:, j])).max(-1))
        e = []
        for v in range(loop_count):
            one = lambda a, v=v: np.asarray(a)[v]  # noqa: E731
            s0 = SimpleNamespace(**{k: a[v, j] for k, a in
                                    zip(("px", "py", "vx", "vy"), start, strict=True)})
            px, py = rollout(_np_ns(), s0, _world(scn, one), _gains(params, None, v), every,
                             first_step=j * every)
            e.append(max(np.abs(px - rec[0][v, j]).max(), np.abs(py - rec[1][v, j]).max()))
        errs["numpy_loop"].append(np.asarray(e))
    tol = TOLERANCE[str(x0.dtype)]
    out = {}
    for k, v in errs.items():
        a = np.stack(v)
        out[k] = {"max_abs_position_error": float(a.max()),
                  "p99_9_abs_position_error": float(np.quantile(a, 0.999)),
                  "fraction_within_tolerance": float((a <= tol).mean()),
                  "segments": int(a.size)}
    return out


def task_baselines(quick: bool) -> dict:
    """Time the four implementations on the same scenarios and steps; check final positions.

    Run in a float64-enabled process: the timings are float32 (as the core figure), the
    equality check float64, where rounding is too small to be amplified over the run.
    """
    import torch

    from benchmarks.common import inputs, median_time

    n, m = 4, 10
    batch, steps = (512, 100) if quick else (4096, 2000)
    loop_count = 2 if quick else 16
    res = {"n_robots": n, "n_obstacles": m, "batch": batch, "n_steps": steps,
           "loop_scenarios": loop_count,
           "numpy_version": np.__version__, "torch_version": torch.__version__}
    timing = {}
    for dtype in ("float32", "float64"):
        params, scn = inputs(n, m, batch, dtype)
        jax_call, compile_s = run_jax(params, scn, steps)
        ref = jax_call()  # warm-up
        out = {"jax": ref}
        reps = 3 if dtype == "float32" else 1
        t_jax, _ = median_time(jax_call, reps)
        t0 = time.perf_counter()
        out["numpy_loop"] = run_numpy_loop(params, scn, steps, loop_count)
        t_loop = time.perf_counter() - t0
        t0 = time.perf_counter()
        out["numpy_batched"] = run_numpy_batched(params, scn, steps)
        t_np = time.perf_counter() - t0
        threads = _best_torch_threads(params, scn)
        t0 = time.perf_counter()
        out["torch_batched"] = run_torch_batched(params, scn, steps)
        t_torch = time.perf_counter() - t0
        rates = {"jax": batch * steps / t_jax, "numpy_loop": loop_count * steps / t_loop,
                 "numpy_batched": batch * steps / t_np, "torch_batched": batch * steps / t_torch}
        errs = {}
        tol = TOLERANCE[dtype]
        for k in ("numpy_loop", "numpy_batched", "torch_batched"):
            px, py = out[k]
            rx, ry = ref[0][: px.shape[0]], ref[1][: px.shape[0]]
            dev = np.maximum(np.abs(px - rx), np.abs(py - ry)).max(axis=-1)  # per variant
            errs[k] = {"max_abs_position_error": float(dev.max()),
                       "median_abs_position_error": float(np.median(dev)),
                       "fraction_within_tolerance": float((dev <= tol).mean())}
        timing[dtype] = {"swarm_steps_per_s": rates, "jax_compile_s": compile_s,
                         "torch_threads": threads,
                         "position_error_vs_jax": errs,
                         "speedup_of_jax": {k: rates["jax"] / v for k, v in rates.items()
                                            if k != "jax"}}
        print(f"  {dtype}: " + ", ".join(f"{k} {v:.3e}/s" for k, v in rates.items())
              + " | within tol " + ", ".join(f"{k} {v['fraction_within_tolerance']:.3f}"
                                             for k, v in errs.items()), flush=True)
    res["results"] = timing
    params, scn = inputs(n, m, batch, "float64")
    res["step_map_check_float64"] = shadow = shadow_check(params, scn, steps)
    print("  step map, float64: " + ", ".join(
        f"{k} {v['fraction_within_tolerance']:.4f} within, max {v['max_abs_position_error']:.1e}"
        for k, v in shadow.items()), flush=True)
    res["tolerance"] = {"abs_position_error": TOLERANCE,
                         "min_fraction_float64": MIN_FRACTION}
    res["check_passed"] = all(v["fraction_within_tolerance"] >= MIN_FRACTION
                              for v in shadow.values())
    return res
