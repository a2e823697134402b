"""Why a formation is not whole: the link graph of a stored run (:mod:`swarm_jax.store`),
sample by sample, and how each robot went round the paper's wall (Fig. 8).

* :func:`formation_diagnosis`: when each pair links and unlinks (eq. 22, ``d <= r_alpha``); the
  link graph at its first connection; every stretch after it in which it is not connected, with
  the pair whose link broke, where, how far apart, how fast, and the nearest obstacle; what a
  link can pull at ``r_alpha`` against what keeps a robot at the velocity limit; which side of
  each arm of :data:`WALL_ARMS` every robot passed; the centroid's direction of motion in the
  figure's frame over time;
* :func:`formation_report` (text) and :func:`plot_formation` (paths with the link graph at its
  first connection and at each break, the pair distances over time).

``docs/wall_formation.py`` runs them on a ``swarm-sim`` run directory (docs/calibration.md).
"""

from __future__ import annotations

import numpy as np

#: The wall of the paper's case 2 as three arms of its printed obstacles (o1-o10, in order):
#: name -> obstacle indices along the arm.
WALL_ARMS: dict[str, tuple[int, ...]] = {
    "east arm (x = 230, y 240-330)": (0, 1, 2, 3),
    "middle arm (y = 240, x 140-230)": (4, 5, 6, 0),
    "west arm (x = 140, y 150-240)": (7, 8, 9, 4),
}


def _components(link: np.ndarray) -> list[set[int]]:
    """The connected components of a symmetric boolean adjacency ``(n, n)``."""
    n, seen, out = link.shape[0], set(), []
    for s in range(n):
        if s in seen:
            continue
        comp, stack = {s}, [s]
        while stack:
            i = stack.pop()
            for j in np.flatnonzero(link[i]):
                if j not in comp:
                    comp.add(int(j))
                    stack.append(int(j))
        seen |= comp
        out.append(comp)
    return out


def _crosses(a0, a1, b0, b1) -> bool:
    """Does the segment ``a0 a1`` cross ``b0 b1`` (complex points)? Both half-open (the end
    point excluded), so that a path through the point two segments share counts once."""
    def cross(p, q):
        return (p.real * q.imag) - (p.imag * q.real)

    d = cross(a1 - a0, b1 - b0)
    if d == 0:  # parallel
        return False
    t, u = cross(b0 - a0, b1 - b0) / d, cross(b0 - a0, a1 - a0) / d
    return bool(0 <= t < 1 and 0 <= u < 1)


def link_graph(z: np.ndarray, r_alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances ``(T, n, n)`` and links ``d <= r_alpha`` (no self-links) of positions
    ``z`` ``(T, n)`` (complex)."""
    d = np.abs(z[:, :, None] - z[:, None, :])
    n = z.shape[1]
    return d, (d <= r_alpha) & ~np.eye(n, dtype=bool)[None]


def formation_diagnosis(ds) -> dict:
    """The diagnosis of a stored run (``swarm_jax.store.read``) as plain numbers."""
    from swarm_jax import store

    params, metrics = store.run_params(ds), store.metrics_of(ds)
    g = params.gains
    r_alpha, r0, r_beta = float(g.r_alpha), float(g.r0), float(g.r_beta)
    t = ds["time"].values.astype(float)
    z = ds["x"].values + 1j * ds["y"].values  # (T, n)
    v = ds["vx"].values + 1j * ds["vy"].values
    obst = ds["obstacle_x"].values[0] + 1j * ds["obstacle_y"].values[0]
    start = ds["start_x"].values + 1j * ds["start_y"].values
    n = z.shape[1]
    d, link = link_graph(z, r_alpha)
    connected = np.array([len(_components(lk)) == 1 for lk in link])
    reach = metrics.get("time_to_target")
    t_reach = float(reach) if reach is not None and np.isfinite(reach) else np.inf  # never

    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    events = {}
    for i, j in pairs:
        lk = link[:, i, j]
        change = np.flatnonzero(np.diff(lk.astype(int))) + 1
        events[(i + 1, j + 1)] = ([(t[0], bool(lk[0]))] if lk[0] else []) + [
            (float(t[c]), bool(lk[c])) for c in change]
    first_link = {i + 1: (float(t[np.argmax(link[:, i].any(1))]) if link[:, i].any()
                          else np.nan) for i in range(n)}

    # what can hold a stretched link: the pull of eq. (24) at r_alpha (beyond, none), against
    # what keeps a robot at the velocity limit: the target term of eqs. (9)-(10) at v_max
    # along the way, k_tp - k_tv v_max (when v_max is below the cruise speed k_tp / k_tv)
    from swarm_jax import fields as F

    kd = F.link_kd(g, store.model_of(ds))
    pull = -float(F.link_magnitude(r_alpha, 1.0 / r_alpha, kd, g))
    surplus = float(g.k_tp) - float(g.k_tv) * float(params.sim.v_max)
    out = {"r_alpha": r_alpha, "r0": r0, "r_beta": r_beta, "t_reach": t_reach,
           "link_pull_at_r_alpha": pull, "target_surplus_at_v_max": surplus,
           "v_max": float(params.sim.v_max), "u_max": float(params.sim.u_max),
           "events": events, "first_link": first_link,
           "metrics": {k: metrics.get(k) for k in (
               "formed_time", "connectivity", "connectivity_after_formed", "time_to_target",
               "first_turn_time", "first_turn_direction", "first_leftward_time",
               "motion_direction", "max_speed", "max_accel", "min_pair_distance",
               "min_obstacle_clearance")}}
    if connected.any():
        k0 = int(np.argmax(connected))
        out["formed"] = float(t[k0])
        out["formed_links"] = [(i + 1, j + 1) for i, j in pairs if link[k0, i, j]]
        way = (t >= t[k0]) & (t <= t_reach)
        out["connected_after_formed"] = float(connected[way].mean())
        breaks = []
        k = k0
        while True:
            off = np.flatnonzero(~connected[k:] & (t[k:] <= t_reach))
            if not off.size:
                break
            b = k + int(off[0])
            back = np.flatnonzero(connected[b:])
            e = b + int(back[0]) if back.size else len(t)
            lost = [(i + 1, j + 1) for i, j in pairs if link[b - 1, i, j] and not link[b, i, j]]
            info = []
            for i, j in ((a - 1, c - 1) for a, c in lost):
                near = [np.abs(obst - z[b, r]) for r in (i, j)]
                info.append({
                    "pair": (i + 1, j + 1), "d_before": float(d[b - 1, i, j]),
                    "d_max": float(d[b:e, i, j].max()), "at": (z[b, i], z[b, j]),
                    "nearest_obstacle": [(int(np.argmin(m)) + 1, float(m.min())) for m in near],
                    "separating": float(((v[b, j] - v[b, i])
                                         * np.conj(z[b, j] - z[b, i])).real / d[b, i, j]),
                    "speeds": (float(abs(v[b, i])), float(abs(v[b, j]))),
                })
            breaks.append({"from": float(t[b]), "to": float(t[e]) if e < len(t) else np.inf,
                           "centroid": complex(z[b].mean()),
                           "components": [sorted(c + 1 for c in comp)
                                          for comp in _components(link[b])],
                           "lost": info})
            if e >= len(t):
                break
            k = e
        out["breaks"] = breaks

    # which way round each arm: through it (between two of its obstacles) or past an end
    sides = {}
    for r in range(n):
        path = np.r_[start[r], z[:, r]]
        row = {}
        for arm, idx in WALL_ARMS.items():
            pts = obst[list(idx)]
            through = sum(_crosses(path[s], path[s + 1], pts[q], pts[q + 1])
                          for s in range(len(path) - 1) for q in range(len(pts) - 1))
            row[arm] = int(through)
        # past the wall's ends: where each robot last crossed the lines of the outer arms
        # eastwards (below y = 150 at x = 140: round the west arm's south end)
        for name, x0 in (("crossed x = 140 at y", 140.0), ("crossed x = 230 at y", 230.0)):
            k = np.flatnonzero((path.real[:-1] < x0) & (path.real[1:] >= x0))
            if k.size:
                s = int(k[-1])
                f = (x0 - path.real[s]) / (path.real[s + 1] - path.real[s])
                row[name] = float(path.imag[s] + f * (path.imag[s + 1] - path.imag[s]))
            else:
                row[name] = np.nan
        sides[r + 1] = row
    out["sides"] = sides

    c_v = v.mean(1)
    out["heading"] = [(float(t[k]), float(np.degrees(np.angle(c_v[k]))), float(abs(c_v[k])))
                      for k in range(len(t)) if (t[k] % 10 == 0 or t[k] in (71, 91, 111, 121))
                      and t[k] <= 200]
    return out


def formation_report(out: dict) -> str:
    """The diagnosis as text."""
    lines = [f"r_alpha = {out['r_alpha']:g}, r0 = {out['r0']:g} (a link breaks "
             f"{out['r_alpha'] - out['r0']:.3g} beyond r0), reached at {out['t_reach']:g} s",
             f"the link's pull at r_alpha (eq. 24; none beyond): "
             f"{out['link_pull_at_r_alpha']:.3g}; the target term at the velocity limit "
             f"v_max = {out['v_max']:g} along the way (k_tp - k_tv v_max, eqs. 9-10): "
             f"{out['target_surplus_at_v_max']:.3g} (input limit u_max = {out['u_max']:g})",
             "metrics: " + ", ".join(f"{k} {v if isinstance(v, str) else f'{v:.4g}'}"
                                     for k, v in out["metrics"].items() if v is not None)]
    lines.append("\nlinks (pair: time linked / unlinked):")
    for (i, j), ev in out["events"].items():
        text = ", ".join(f"{'+' if on else '-'}{tt:g}" for tt, on in ev) or "never linked"
        lines.append(f"  {i}-{j}: {text}")
    lines.append("first linked: " + ", ".join(f"robot {r} at {tt:g} s"
                                              for r, tt in out["first_link"].items()))
    if "formed" not in out:
        lines.append("the link graph never connects")
    else:
        links = out["formed_links"]
        kind = "a tree: any one link lost disconnects it" if len(links) == len(
            out["first_link"]) - 1 else "with a cycle"
        lines.append(f"\nfirst connected at {out['formed']:g} s with {len(links)} links "
                     f"{links} ({kind}); connected in {out['connected_after_formed']:.1%} of "
                     "the samples from then to reaching")
        for b in out["breaks"]:
            lines.append(f"  not connected {b['from']:g}-{b['to']:g} s, components "
                         f"{b['components']}, centroid ({b['centroid'].real:.0f}, "
                         f"{b['centroid'].imag:.0f})")
            for x in b["lost"]:
                (a, c) = x["at"]
                near = "; ".join(f"robot {r}: obstacle o{o} at {dd:.1f}" for r, (o, dd) in
                                 zip(x["pair"], x["nearest_obstacle"], strict=True))
                lines.append(
                    f"    link {x['pair'][0]}-{x['pair'][1]} lost at ({a.real:.0f}, "
                    f"{a.imag:.0f}) / ({c.real:.0f}, {c.imag:.0f}): {x['d_before']:.2f} "
                    f"apart the sample before, up to {x['d_max']:.2f} while broken, "
                    f"separating at {x['separating']:.3f}, speeds {x['speeds'][0]:.2f} and "
                    f"{x['speeds'][1]:.2f}; nearest obstacles {near}")
    lines.append("\nround the wall (crossings of each arm between its obstacles; where each "
                 "robot last crossed the outer arms' lines eastwards):")
    for r, row in out["sides"].items():
        lines.append(f"  robot {r}: " + ", ".join(
            f"{k} {v:.0f}" if "crossed" in k else f"through the {k.split(' (')[0]} {v}x"
            for k, v in row.items()))
    lines.append("\ncentroid's motion in the figure's frame (t s, direction deg from +x, "
                 "speed):")
    lines.append("  " + "; ".join(f"{tt:g}: {a:.0f} ({s:.2f})" for tt, a, s in out["heading"]))
    return "\n".join(lines)


def plot_formation(ds, out: dict):
    """The paths with the link graph where it broke and where it first connected (left), the
    pair distances and the neighbour radius over time (right), from a stored run and its
    :func:`formation_diagnosis`."""
    from swarm_jax import plots as P
    from swarm_jax import store

    plt = P.plt
    scn, traj = store.scenario_of(ds), store.trajectory_of(ds)
    z = ds["x"].values + 1j * ds["y"].values
    t = ds["time"].values.astype(float)
    d, link = link_graph(z, out["r_alpha"])
    fig, (a, b) = plt.subplots(1, 2, figsize=(14, 5.6), dpi=100,
                               gridspec_kw={"width_ratios": [1, 1.25]})
    P.plot_trajectory(scn, traj, out["r_beta"], out["r_alpha"], ax=a, n_snapshots=0,
                      title="paths; links at first connection (black) and at each break (red)")
    marks = [(out.get("formed"), "k")] + [(br["from"], "tab:red") for br in out.get("breaks", [])]
    for tt, colour in marks:
        if tt is None:
            continue
        k = int(np.argmin(np.abs(t - tt)))
        for i, j in zip(*np.nonzero(np.triu(link[k], 1)), strict=True):
            a.plot([z[k, i].real, z[k, j].real], [z[k, i].imag, z[k, j].imag], color=colour,
                   lw=1.5)
        a.plot(z[k].real, z[k].imag, "o", color=colour, ms=4)
        a.annotate(f"{tt:g} s", (z[k].real.mean(), z[k].imag.mean() - 12), color=colour,
                   fontsize=8, ha="center")
    a.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize=7)
    n = z.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            b.plot(t, d[:, i, j], lw=1.2, label=f"$d_{{{i + 1}{j + 1}}}$")
    b.axhline(out["r_alpha"], color="k", ls=":", lw=1, label=r"$r^\alpha$")
    b.axhline(out["r0"], color="k", ls="--", lw=0.8, label=r"$r_0^\alpha$")
    if "formed" in out:
        b.axvline(out["formed"], color="k", lw=0.8)
    for br in out.get("breaks", []):
        b.axvspan(br["from"], min(br["to"], t[-1]), color="tab:red", alpha=0.12)
    if np.isfinite(out["t_reach"]):
        b.axvline(out["t_reach"], color="tab:green", lw=0.8)
    b.set_ylim(15, 30)
    b.set_xlabel("time (s)")
    b.set_ylabel("distance between robots")
    b.set_title("pairs near the neighbour radius: connected from the black line; red: not "
                "connected; green: reached", fontsize=9)
    b.legend(ncol=4, fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig
