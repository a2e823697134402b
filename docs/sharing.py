"""What each reading of the shared obstacle term (eq. 11) does as the swarm grows: the tables of
docs/large_swarms.md.

    python docs/sharing.py [--sizes 4 16 64 256] [--steps 9000] [--count 2] [--out FILE]
    python docs/sharing.py --table scaling [--sizes 16 64 256 1024] [--steps 12000] [--count 1]

Readings (``model.obstacle_sum``, everything else the calibrated default, limits ``paper``):
``sum`` (eq. 11 as printed), ``mean`` (the calibrated default), ``own`` and ``neighbourhood``
(the mean over each robot's linked robots and itself). Two parts:

* the paper's cases (``scenarios.PAPER_CASES``, 4 robots, 600 s, the dense path): ``mean``
  against ``neighbourhood``, with the share of samples at which every robot is linked to every
  other (there the two readings are the same law) and the first time the two runs part;
* large scenes of :mod:`swarm_jax.maps` at each ``N`` of ``--sizes``: ``--count`` forests
  (800 x 500, trees 40 apart, random rotation) and mazes (3 x 3 cells of 200, 400 from
  N = 256 on so that the start lattice fits), seeds 0.., ``--steps`` steps of 0.05 s, the
  neighbour path where ``sim.neighbours=auto`` takes it. One ``simulate`` call per reading
  and N (the scenes of both families in one batch).

``--table scaling`` (the scaling table: no paper cases, ``--readings`` default ``mean`` and
``neighbourhood``, ``--scale lattice``) sizes the large scenes by the start lattice instead:
every length of a scene (the forest's rectangle, the maze's cell) is ``f`` times the one above,
``f`` the smallest power of two whose maze cell of ``200 f`` holds the lattice (1 up to
N = 81, 2 up to 361, 4 up to 1 521), and the run is ``f`` times ``--steps`` long, so that the
way to the target, which grows with ``f``, can still be covered in time at the speed limit.
Trees stay ``tree_spacing`` apart (a larger forest has more of them), walls ``point_spacing``.

Columns, averaged over the scenes (counts summed): ``reached`` the metric (every robot within
``goal_radius`` = 25 of the target, which a lattice of more than a few robots at ``r0`` = 20
cannot satisfy), ``centroid in`` the scenes whose centroid came within 25 of the target and
``t centroid`` its first time; ``obstacle contacts`` the samples (every 0.5 s) with a robot
within ``robot_radius`` of an obstacle point, ``robot contacts`` the samples with two robots
closer than ``2 robot_radius``, ``collisions`` the metric's contact episodes (every step, both
kinds); ``formation error``, ``connectivity``, ``max speed`` the metrics; ``wall s`` the call's
wall time (compilation included) for the whole batch (both families), ``wall s / variant`` that
divided by the batch's size. The scaling table adds ``scale`` (``f``), ``steps`` and ``start
dist.`` (the centroid's distance to the target at the first sample, 0.5 s in).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import time

import jax
import numpy as np

READINGS = ("sum", "mean", "own", "neighbourhood")

#: The maze cell and forest rectangle at scale 1 (``--scale lattice`` multiplies them by f).
MAZE_CELL = 200.0
FOREST_SIZE = (800.0, 500.0)


def lattice_scale(n: int, pitch: float = 20.0, point_spacing: float = 6.0) -> int:
    """The scale ``f`` of the scaling table: the smallest power of two whose maze cell of
    ``MAZE_CELL * f`` holds the start lattice of ``n`` robots at ``pitch`` (with a wall point's
    spacing each side, as :func:`swarm_jax.maps.make_map` asks)."""
    side = math.ceil(math.sqrt(n)) * pitch
    f = 1
    while side + 2 * point_spacing > MAZE_CELL * f:
        f *= 2
    return f


def scene_specs(n: int, scale: str = "fixed") -> tuple[dict, int]:
    """The ``MapSpec`` of each family at ``n`` robots and the scale ``f`` of the run's length.

    ``fixed``: forests of ``FOREST_SIZE``, maze cells of 200 (400 where the lattice needs it),
    ``f`` = 1; ``lattice``: every length times :func:`lattice_scale`."""
    from swarm_jax import maps as MP

    if scale == "lattice":
        f = lattice_scale(n)
        size, cell = (FOREST_SIZE[0] * f, FOREST_SIZE[1] * f), MAZE_CELL * f
    else:  # the lattice's fit decides the maze cell only: 200, or 400 where it does not fit
        f, size = 1, FOREST_SIZE
        cell = MAZE_CELL if lattice_scale(n) == 1 else 2 * MAZE_CELL
    specs = {
        "forest": MP.MapSpec(family="forest", n_robots=n, size=size, rotation="random"),
        "maze": MP.MapSpec(family="maze", n_robots=n, maze_cells=(3, 3), maze_cell=cell),
    }
    return specs, f


def _contacts(px, py, obstacles, radius):
    """Samples with a robot-obstacle contact and samples with a robot-robot contact, one
    scene: ``px, py (T, n)``, ``obstacles (m, 2)``."""
    from scipy.spatial import cKDTree

    pts = np.stack([px, py], -1)  # (T, n, 2)
    tree = cKDTree(obstacles)
    d, _ = tree.query(pts.reshape(-1, 2), k=1)
    obst = (d.reshape(px.shape) < radius).any(-1)
    robot = np.array([len(cKDTree(p).query_pairs(2 * radius)) > 0 for p in pts])
    return int(obst.sum()), int(robot.sum())


def _all_linked(px, py, r_alpha):
    """Per sample (``px, py (T, n)``): is every pair of robots within ``r_alpha``?"""
    d = np.hypot(px[:, :, None] - px[:, None, :], py[:, :, None] - py[:, None, :])
    return (d <= r_alpha).all((1, 2))


def run(scn, model, sim):
    import swarm_jax as sj

    t0 = time.perf_counter()
    m, traj = sj.simulate(sj.Params(), scn, model, sim)
    m = {k: np.asarray(v) for k, v in vars(m).items()}
    traj = {k: np.asarray(getattr(traj, k)) for k in ("t", "px", "py")}
    return m, traj, time.perf_counter() - t0


def summary(scn, m, traj, wall, mp) -> dict:
    """One row: the columns of the module's docstring, over the scenes of a batch."""
    tx, ty = np.asarray(scn.target_x), np.asarray(scn.target_y)
    rmask = np.asarray(scn.robot_mask, bool)
    count = tx.shape[0]
    centroid_t, obst, robot = [], 0, 0
    for b in range(count):
        px, py = traj["px"][b][:, rmask[b]], traj["py"][b][:, rmask[b]]
        dist = np.hypot(px.mean(1) - tx[b], py.mean(1) - ty[b])
        hit = np.flatnonzero(dist <= mp.goal_radius)
        centroid_t.append(traj["t"][b][hit[0]] if hit.size else np.nan)
        om = np.asarray(scn.obstacle_mask[b], bool)
        o = np.stack([np.asarray(scn.obstacle_x[b])[om], np.asarray(scn.obstacle_y[b])[om]], -1)
        a, r = _contacts(px, py, o, mp.robot_radius + mp.obstacle_radius)
        obst, robot = obst + a, robot + r
    centroid_t = np.asarray(centroid_t, float)
    reached = m["reached"].astype(bool)
    return {
        "reached": f"{int(reached.sum())}/{count}",
        "centroid in": f"{int(np.isfinite(centroid_t).sum())}/{count}",
        "t centroid (s)": np.nanmean(centroid_t) if np.isfinite(centroid_t).any() else np.nan,
        "final dist.": float(m["final_distance"].mean()),
        "obstacle contacts": obst,
        "robot contacts": robot,
        "collisions": int(m["collisions"].sum()),
        "min clearance": float(m["min_obstacle_clearance"].min()),
        "formation error": float(np.nanmean(m["formation_error"])),
        "connectivity": float(m["connectivity"].mean()),
        "max speed": float(m["max_speed"].max()),
        "wall s": round(wall, 1),
    }


def _start_distance(scn, traj) -> float:
    """The centroid's distance to the target at the first sample (0.5 s in), averaged over the
    batch."""
    rmask = np.asarray(scn.robot_mask, bool)
    d = [np.hypot(traj["px"][b][0][rmask[b]].mean() - np.asarray(scn.target_x)[b],
                  traj["py"][b][0][rmask[b]].mean() - np.asarray(scn.target_y)[b])
         for b in range(rmask.shape[0])]
    return float(np.mean(d))


def paper_cases(steps: int):
    """``mean`` against ``neighbourhood`` on the paper's cases: a table (one row per reading
    and case)."""
    import pandas as pd

    import swarm_jax as sj
    from swarm_jax import scenarios as S

    names = list(S.PAPER_CASES)
    scn = S.stack([S.PAPER_CASES[k]() for k in names])
    sim = sj.SimOptions(n_steps=steps, record_every=10)
    p = sj.Params()
    out = {}
    for reading in ("mean", "neighbourhood"):
        model = dataclasses.replace(sj.ModelOptions(), obstacle_sum=reading)
        out[reading] = run(scn, model, sim)
    rows = []
    tm, th = out["mean"][1], out["neighbourhood"][1]
    for b, case in enumerate(names):
        apart = np.hypot(th["px"][b] - tm["px"][b], th["py"][b] - tm["py"][b]).max(-1)
        first = np.flatnonzero(apart > 1e-3)
        for reading, (m, traj, _) in out.items():
            linked = _all_linked(traj["px"][b], traj["py"][b], float(p.gains.r_alpha))
            rows.append({
                "case": case, "reading": reading,
                "reached": (f"{m['time_to_target'][b]:.0f} s" if m["reached"][b]
                            else "not reached"),
                "success": bool(m["success"][b]),
                "formation error": float(m["formation_error"][b]),
                "connectivity": float(m["connectivity"][b]),
                "min clearance": float(m["min_obstacle_clearance"][b]),
                "collisions": int(m["collisions"][b]),
                "max speed": float(m["max_speed"][b]),
                "all linked (share of samples)": float(linked.mean()),
                "runs part at (s)": float(traj["t"][b][first[0]]) if first.size else math.nan,
            })
    return pd.DataFrame(rows)


def _part(tree, part: slice):
    return jax.tree_util.tree_map(lambda a: np.asarray(a)[part], tree)


def large_scenes(sizes, steps: int, count: int, families=("forest", "maze"),
                 readings=READINGS, scale: str = "fixed"):
    """One row per N, family and reading; the scenes of every family at one N in one batch
    (one ``simulate`` call, one compiled program, per reading and N). ``scale``: how the scenes
    (and, for ``lattice``, the run's length) grow with N (:func:`scene_specs`)."""
    import pandas as pd

    import swarm_jax as sj
    from swarm_jax import maps as MP
    from swarm_jax import scenarios as S

    mp = sj.Params().metric
    rows = []
    for n in sizes:
        specs, f = scene_specs(n, scale)
        sim = sj.SimOptions(n_steps=steps * f, record_every=10)
        scn = S.stack([MP.make_batch(specs[fam], 0, count) for fam in families])
        for reading in readings:
            model = dataclasses.replace(sj.ModelOptions(), obstacle_sum=reading)
            m, traj, wall = run(scn, model, sim)
            for i, family in enumerate(families):
                part = slice(i * count, (i + 1) * count)
                row = {"N": n, "scene": family, "reading": reading}
                parts = [_part(x, part) for x in (scn, m, traj)]
                if scale == "lattice":
                    row.update({"scale": f, "steps": steps * f,
                                "start dist.": _start_distance(parts[0], parts[2])})
                row.update(summary(*parts, wall, mp))
                row["wall s / variant"] = round(wall / (count * len(families)), 1)
                rows.append(row)
                print(pd.DataFrame([row]).to_markdown(index=False, floatfmt=".2f"), flush=True)
    return pd.DataFrame(rows)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--table", choices=("readings", "scaling"), default="readings",
                    help="readings: the paper cases and the four readings in fixed scenes; "
                         "scaling: mean and neighbourhood in scenes sized by the start lattice")
    ap.add_argument("--sizes", type=int, nargs="+", default=None,
                    help="swarm sizes (default 4 16 64; scaling: 16 64 256 1024)")
    ap.add_argument("--steps", type=int, default=None,
                    help="steps of the large scenes (default 9000; scaling: 12000 at scale 1)")
    ap.add_argument("--paper-steps", type=int, default=12000, help="steps of the paper cases")
    ap.add_argument("--count", type=int, default=None,
                    help="scenes per family and N (default 2; scaling: 1)")
    ap.add_argument("--readings", nargs="+", choices=READINGS, default=None,
                    help="readings of the large scenes (default all four; scaling: mean "
                         "neighbourhood)")
    ap.add_argument("--scale", choices=("fixed", "lattice"), default=None,
                    help="how the scenes grow with N (default fixed; scaling: lattice)")
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--out", help="also write the tables (Markdown) to this file")
    a = ap.parse_args(argv)
    # the neighbour lists' overflow reruns (level INFO) explain a call's wall time: print them
    logging.basicConfig(format="%(name)s: %(message)s")
    logging.getLogger("swarm_jax.neighbours").setLevel(logging.INFO)
    scaling = a.table == "scaling"
    sizes = a.sizes if a.sizes is not None else ([16, 64, 256, 1024] if scaling else [4, 16, 64])
    steps = a.steps if a.steps is not None else (12000 if scaling else 9000)
    count = a.count if a.count is not None else (1 if scaling else 2)
    readings = a.readings or (("mean", "neighbourhood") if scaling else READINGS)
    scale = a.scale or ("lattice" if scaling else "fixed")
    if min(sizes) < 1 or steps < 1 or count < 1:
        ap.error(f"--sizes, --steps and --count must be >= 1, not {sizes}, {steps}, {count}")
    parts = []
    if not (a.skip_paper or scaling):
        df = paper_cases(a.paper_steps)
        parts.append("### The paper's cases, mean against neighbourhood\n\n"
                     + df.to_markdown(index=False, floatfmt=".2f"))
        print(parts[-1], flush=True)
    if sizes:
        df = large_scenes(sizes, steps, count, readings=readings, scale=scale)
        title = "Scaling" if scaling else "Large scenes"
        parts.append(f"### {title}\n\n" + df.to_markdown(index=False, floatfmt=".2f"))
        print(parts[-1], flush=True)
    if a.out:
        with open(a.out, "w") as f:
            f.write("\n\n".join(parts) + "\n")


if __name__ == "__main__":
    main()
