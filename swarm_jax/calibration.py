"""Calibration to the paper's figures: score every reading and set of limits against what
*Path Planning for a Formation of Autonomous Robots in an Unknown Environment Using Artificial
Force Fields* reports, rank them, and check the winner's robustness.

What the paper reports (Sec. IV), and how it is read here:

* Case 1 (Figs. 6-7, U-shaped obstacle, clockwise field): the swarm "follow[s] the clockwise
  rotational direction around the obstacles", escapes "without breaking the formation" with
  "the distance between the neighboring robots ... kept constant", and reaches the target at
  t = 270 s. Criteria: reached (``success``: no collision, finite, within the limits), a
  clockwise sweep about the sensed obstacles (``swept_angle < 0``), past their upper side (the
  left of the start-to-target line, ``passed_side = +1``), formation error below 1 length unit;
  residuals: ``|time_to_target - 270| / 270`` and ``shape_distortion / r0``.
* Case 2 (Fig. 8, wall, counter-clockwise field): "the motion direction of these robots is
  driven towards the left of this wall-shaped obstacle (counter-clockwise direction) at time
  t = 120 s", the formation is not broken, the target is reached. Criteria: reached, formation
  error below 1, and "towards the left" under one of its two readings (:data:`LEFT`, the
  ``left`` argument): ``turn``, the first large heading change is a left turn
  (``first_turn_direction = +1``, the heading turning counter-clockwise; residual
  ``|first_turn_time - 120| / 120``), or ``figure``, the motion points to the figure's left at
  t = 120 s (``motion_direction`` within ``metric.left_cone`` of -x; residual
  ``|first_leftward_time - 120| / 120``). Both are computed for every run; one is scored.
  Residual ``shape_distortion / r0``.
* Both: the "limited velocity": no robot ever faster than ``overspeed_factor`` (2) times the
  cruise speed ``k_tp / k_tv`` (``overspeed_time == 0``); and "without breaking the
  formation": once the link graph first connects, connected in at least
  :data:`CONNECTED_KEPT` of the samples up to reaching (``connectivity_after_formed``).

Each case is run from the printed start positions and from perturbed copies of them (the
calibration study's ``start_jitter`` scenarios): a criterion counts as the fraction of those
starts that meet it, a residual as its mean over them. :func:`rank` turns a calibration sweep
(``swarm_jax/conf/sweep/calibration.yaml``) into one row per reading and parameter point, scored
``failed + residual`` (criteria missed, averaged over the starts, plus the residuals).
Combinations within a tolerance of the best score are ties; among them :func:`winner` takes
the one departing least from the paper's text. :func:`robustness` reruns it with other steps,
RK4, float64 and fresh perturbed starts. ``swarm-calibrate`` does all of it, refining the grid
round the best point, and draws the winner's Figs. 6-8.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from swarm_jax import names as N
from swarm_jax.params import ModelOptions, Params, SimOptions, flat_params, replace_flat

CASES: tuple[str, str] = ("paper_u_trap", "paper_wall")

#: What the paper reports, per case (Sec. IV), in the terms of :mod:`swarm_jax.metrics`.
PAPER: dict[str, dict[str, float]] = {
    "paper_u_trap": {"time_to_target": 270.0, "swept_angle_sign": -1.0, "passed_side": 1.0},
    "paper_wall": {"first_turn_time": 120.0, "first_turn_direction": 1.0},
}

#: A formation is "kept" when its RMS deviation from ``r0`` stays below this (length units).
FORMATION_KEPT = 1.0

#: A formation, once made, is "not broken" when its link graph is connected in at least this
#: share of the samples from its first connection to reaching (``connectivity_after_formed``).
CONNECTED_KEPT = 0.9

#: The hard criteria scored under either reading of "left", as ``(name, description)``; a
#: combination's rank counts how many it fails (:func:`criteria` adds the left one).
CRITERIA: tuple[tuple[str, str], ...] = (
    ("u_success", "case 1 reached: no collision, finite, within the limits"),
    ("u_clockwise", "case 1 goes round clockwise (swept angle < 0)"),
    ("u_upper", "case 1 passes the obstacles on their upper side (left of the way)"),
    ("u_formation", f"case 1 formation error < {FORMATION_KEPT:g}"),
    ("u_connected", f"case 1 link graph connected in >= {CONNECTED_KEPT:.0%} of the samples "
                    "from its formation to reaching"),
    ("u_limited", "case 1 never above 2x the cruise speed"),
    ("w_success", "case 2 reached: no collision, finite, within the limits"),
    ("w_formation", f"case 2 formation error < {FORMATION_KEPT:g}"),
    ("w_connected", f"case 2 link graph connected in >= {CONNECTED_KEPT:.0%} of the samples "
                    "from its formation to reaching"),
    ("w_limited", "case 2 never above 2x the cruise speed"),
)

#: The two readings of Fig. 8's "driven towards the left of this wall-shaped obstacle
#: (counter-clockwise direction) at time t = 120 s": reading -> (criterion, description,
#: residual). ``turn``: the heading turns counter-clockwise (the swarm's own frame);
#: ``figure``: the motion points to the left of the figure (-x). Both are computed for every
#: run (:func:`rank`), the one named scores.
LEFT: dict[str, tuple[str, str, str]] = {
    "turn": ("w_left", "case 2 first large turn is to the left (counter-clockwise)",
             "w_turn_residual"),
    "figure": ("w_leftward", "case 2 moves towards the figure's left (-x) at t = 120 s",
               "w_leftward_residual"),
}

#: The continuous residuals summed for the ranking under either reading (NaN counts as 1:
#: nothing to compare; :func:`residuals` adds the left one). The formation residual is the
#: shape distortion (how much the linked distances drift after the formation settles) over
#: r0: Fig. 7's "kept constant". Not the worst formation error: that counts only the pairs
#: within r_alpha, so it shrinks with r_alpha by construction.
RESIDUALS: tuple[str, ...] = ("u_time_residual", "u_formation_residual", "w_formation_residual")


def _left(left: str) -> tuple[str, str, str]:
    if left not in LEFT:
        raise ValueError(f"left must be one of {list(LEFT)} (the readings of Fig. 8's "
                         f"'towards the left'), got {left!r}")
    return LEFT[left]


def criteria(left: str = "turn") -> tuple[tuple[str, str], ...]:
    """The hard criteria scored under the reading ``left`` of :data:`LEFT`."""
    name, desc, _ = _left(left)
    return CRITERIA + ((name, desc),)


def residuals(left: str = "turn") -> tuple[str, ...]:
    """The residuals summed under the reading ``left`` of :data:`LEFT`."""
    return RESIDUALS + (_left(left)[2],)

_KEYS = ("reading", "point")

#: Per-run criteria and residuals, computed run by run before the average over the starts.
_PER_RUN = {
    "paper_u_trap": {
        "u_success": lambda r: r["success"].astype(bool),
        "u_clockwise": lambda r: r["swept_angle"] < 0,
        "u_upper": lambda r: r["passed_side"] == PAPER["paper_u_trap"]["passed_side"],
        "u_formation": lambda r: r["formation_error"] < FORMATION_KEPT,
        "u_connected": lambda r: r["connectivity_after_formed"] >= CONNECTED_KEPT,
        "u_limited": lambda r: r["overspeed_time"] == 0,
        "u_time_residual": lambda r: (r["time_to_target"] - 270.0).abs() / 270.0,
        "u_formation_residual": lambda r: r["shape_distortion"] / r["gains.r0"],
    },
    "paper_wall": {
        "w_success": lambda r: r["success"].astype(bool),
        "w_left": lambda r: (r["first_turn_direction"]
                             == PAPER["paper_wall"]["first_turn_direction"]),
        # moving within left_cone of -x at direction_time (120 s): |direction| near 180
        "w_leftward": lambda r: r["motion_direction"].abs() >= 180.0 - r["metric.left_cone"],
        "w_formation": lambda r: r["formation_error"] < FORMATION_KEPT,
        "w_connected": lambda r: r["connectivity_after_formed"] >= CONNECTED_KEPT,
        "w_limited": lambda r: r["overspeed_time"] == 0,
        "w_turn_residual": lambda r: (r["first_turn_time"] - 120.0).abs() / 120.0,
        "w_leftward_residual": lambda r: (r["first_leftward_time"] - 120.0).abs() / 120.0,
        "w_formation_residual": lambda r: r["shape_distortion"] / r["gains.r0"],
    },
}

#: Metrics reported per case (medians over the starts; ``motion_direction``: the circular
#: mean) beside the criteria.
_REPORTED = ("time_to_target", "first_turn_time", "first_leftward_time", "motion_direction",
             "formation_error", "formation_error_max", "shape_distortion", "connectivity",
             "connectivity_after_formed", "max_speed", "max_accel", "swept_angle",
             "min_pair_distance", "min_obstacle_clearance", "links_time", "formed_time")


def circular_mean(degrees: pd.Series) -> float:
    """The mean direction of angles in degrees (NaN left out; NaN if none): the median of
    179 and -179 would read 0, a direction neither run took."""
    z = np.exp(1j * np.deg2rad(degrees.dropna().to_numpy(float)))
    return float(np.rad2deg(np.angle(z.mean()))) if z.size else math.nan


def rank(df: pd.DataFrame, left: str = "turn") -> pd.DataFrame:
    """One row per (reading, point) of a calibration table: parameters, model switches, the
    fraction of each case's starts that meet each criterion (both readings of "left"
    included), the residuals averaged over the starts (NaN counts 1), the medians of the
    reported metrics, ``failed`` (the criteria of :func:`criteria` ``(left)`` missed, averaged
    over the starts), ``residual`` (the residuals of :func:`residuals` ``(left)`` summed),
    ``score = failed + residual`` and ``rank`` (1 = best).

    A case's starts are its rows whose ``scenario.family`` is the case: the printed start
    positions and any perturbed copies of them (``scenario.start_jitter``), so that a
    combination scores well only if the paper's behaviour does not hinge on the exact starts.
    """
    crit, res = [c for c, _ in criteria(left)], list(residuals(left))
    missing = sorted({"connectivity_after_formed", "first_leftward_time", "motion_direction",
                      "metric.left_cone"} - set(df.columns))
    if missing:
        raise ValueError(f"the calibration table lacks {missing}: it was run before those "
                         "metrics existed; run the study again")
    keep = [c for c in df.columns if N.group(c) in ("gains", "sim", "model")]
    parts = []
    for case, tag in zip(CASES, ("u", "w"), strict=True):
        rows = df[df["scenario.family"] == case]
        if rows.empty:
            raise ValueError(f"the calibration table holds no run of the paper case {case!r}; "
                             f"families found: {sorted(df['scenario.family'].unique())}")
        per = rows[list(_KEYS) + keep].copy()
        funcs = _PER_RUN[case]
        for name, f in funcs.items():
            per[name] = f(rows).astype(float)
            if name.endswith("_residual"):
                per[name] = per[name].fillna(1.0)
        for m in _REPORTED:
            per[f"{tag}_{m}"] = rows[m].astype(float)
        per[f"{tag}_starts"] = 1
        how = {**{n: "mean" for n in funcs}, **{f"{tag}_{m}": "median" for m in _REPORTED},
               f"{tag}_motion_direction": circular_mean, f"{tag}_starts": "sum"}
        g = per.groupby(list(_KEYS), sort=False)
        parts.append((g[keep].first(), g.agg(how)))
    (params, u), (_, w) = parts
    idx = u.index.intersection(w.index)
    out = pd.concat([params.loc[idx], u.loc[idx], w.loc[idx]], axis=1)
    out["failed"] = (1.0 - out[crit]).sum(axis=1)
    out["residual"] = out[res].sum(axis=1)
    out["score"] = out["failed"] + out["residual"]
    out = out.sort_values(["score"], kind="stable").reset_index()
    out.insert(0, "rank", np.arange(1, len(out) + 1))
    return out


def deduplicate(ranked: pd.DataFrame) -> pd.DataFrame:
    """Leave out the combinations that repeat another one: the damping sign -1 with
    ``k_ov = 0`` (the damping term vanishes, so it is the +1 row)."""
    sign_moot = (ranked["gains.k_ov"] == 0) & (ranked["model.obstacle_damping_sign"] == -1)
    return ranked[~sign_moot].reset_index(drop=True)


def departures(ranked: pd.DataFrame) -> pd.Series:
    """How far each row departs from the paper's text: the reading switches that differ from
    the literal reading, plus one for a nonzero obstacle damping (Table I has none)."""
    from swarm_jax.params import PAPER_LITERAL

    n = pd.Series(0, index=ranked.index)
    for f in dataclasses.fields(ModelOptions):
        n += (ranked[f"model.{f.name}"].astype(str) != str(getattr(PAPER_LITERAL, f.name)))
    return n + (ranked["gains.k_ov"] != 0).astype(int)


def contenders(ranked: pd.DataFrame, tolerance: float) -> pd.DataFrame:
    """The rows as good as the best: a score within ``tolerance`` of the best score; with
    their ``departures``, fewest first, then lowest score."""
    if ranked.empty:
        raise ValueError("nothing to choose from: the ranked table is empty")
    near = ranked[ranked["score"] <= ranked["score"].min() + tolerance].copy()
    near["departures"] = departures(near)
    return near.sort_values(["departures", "score"], kind="stable")


def winner(ranked: pd.DataFrame, tolerance: float) -> pd.Series:
    """The chosen combination: among the :func:`contenders`, the one that departs least from
    the paper's text, then the lowest score (scores closer than ``tolerance`` are ties)."""
    return contenders(ranked, tolerance).iloc[0]


def perturbed_cases(copies: int, jitter: float, seed: int):
    """``copies`` starts of each paper case moved within ``+-jitter``: a batch ``(2 copies,)``,
    case 1 first. Seeds ``seed`` and ``seed + 1``."""
    from swarm_jax import scenarios as S

    return S.stack([S.jitter_starts(S.stack([S.PAPER_CASES[c]()] * copies), seed + i, jitter)
                    for i, c in enumerate(CASES)])


def refined_values(values: list[float], best: float, num: int = 5) -> list[float]:
    """A finer grid round ``best`` on a coarse axis of ``values``: ``num`` points spaced
    geometrically from its lower to its upper neighbour; past an end of the axis, as far
    again as the other neighbour (a geometric mirror), so that an optimum on the edge of the
    coarse grid is looked for beyond it. Axes holding 0, and an infinite ``best``, keep their
    coarse values."""
    vals = sorted(values)
    if best not in vals:
        raise ValueError(f"{best} is not one of the coarse values {vals}")
    if math.isinf(best) or min(vals) <= 0 or len(vals) == 1:
        return vals
    i = vals.index(best)
    up = vals[i + 1] if i + 1 < len(vals) and math.isfinite(vals[i + 1]) else None
    lo = vals[i - 1] if i > 0 else None
    up = up if up is not None else (best * best / lo if lo else 2 * best)
    lo = lo if lo is not None else best * best / up
    grid = np.geomspace(lo, up, num)
    grid[np.argmin(np.abs(np.log(grid / best)))] = best  # the coarse optimum itself
    return [float(v) for v in np.round(grid, 4)]


def model_of(row: pd.Series) -> ModelOptions:
    """The :class:`ModelOptions` of a ranked row (its ``model.*`` columns)."""
    kw = {}
    for f in dataclasses.fields(ModelOptions):
        v = row[f"model.{f.name}"]
        kw[f.name] = type(getattr(ModelOptions(), f.name))(v.item() if hasattr(v, "item")
                                                           else v)
    return ModelOptions(**kw)


def params_of(row: pd.Series, base: Params | None = None) -> Params:
    """The :class:`Params` of a ranked row (every ``gains.*`` / ``sim.*`` column it holds)."""
    base = Params() if base is None else base
    names = [k for k in flat_params(base) if k in row.index]
    return replace_flat(base, **{k: float(row[k]) for k in names})


def describe(row: pd.Series) -> str:
    """One line: the switches, the limits and the radii of a ranked row."""
    m = model_of(row)
    lim = ", ".join(f"{k}={float(row[N.join('sim', k)]):g}" for k in ("v_max", "u_max"))
    return (f"{m.describe()}; {lim}; r_alpha={float(row['gains.r_alpha']):g}, "
            f"k_ov={float(row['gains.k_ov']):g}")


def markdown(ranked: pd.DataFrame, k: int = 15, left: str = "turn") -> str:
    """The top ``k`` rows as a Markdown table: switches, limits, score, the criteria of
    :func:`criteria` ``(left)`` missed (with the fraction of starts that met them), both
    readings of "left" (fractions of the wall's starts), and the medians of the main
    metrics."""
    cols = ["rank", "score", "failed", "residual", "model.obstacle_sum",
            "model.rotation_gain_force", "model.rotation_gain_norm", "model.link_kd",
            "model.link_kd_sign", "model.obstacle_damping_sign", "sim.v_max", "sim.u_max",
            "gains.r_alpha", "gains.k_ov", "u_time_to_target", "w_left", "w_first_turn_time",
            "w_leftward", "w_first_leftward_time", "u_connectivity_after_formed",
            "w_connectivity_after_formed", "u_formation_error", "w_formation_error",
            "u_shape_distortion", "w_shape_distortion"]
    t = ranked.head(k)[cols].copy()
    t.columns = [N.leaf(c) for c in cols]
    t["misses (fraction of starts meeting it)"] = [
        ", ".join(f"{c} ({r[c]:.2f})" for c, _ in criteria(left) if r[c] < 1)
        for _, r in ranked.head(k).iterrows()]
    return t.to_markdown(index=False, floatfmt=".3g")


def robustness(model: ModelOptions, params: Params, n_steps: int = 12000,
               jitter: float = 2.0, copies: int = 64, seed: int = 0) -> pd.DataFrame:
    """Rerun a combination on both paper cases with other steps (``dt`` halved and doubled,
    the simulated time kept), RK4, float64, and ``copies`` starts perturbed by ``+-jitter``
    (one batch per case). One row per (check, case): successes out of the runs, the runs
    turning left first, moving to the figure's left at ``direction_time``, going round
    clockwise and keeping the formation connected (:data:`CONNECTED_KEPT`), and the medians of
    the time to target, the first turn's and first leftward motion's times, the connectivity
    after formation and the formation error."""
    import jax

    from swarm_jax import scenarios as S
    from swarm_jax.rollout import simulate

    dt0 = float(params.sim.dt)
    rows = []

    def run(label, p, scn, sim, groups, dtype="float32"):
        with jax.enable_x64(dtype == "float64"):
            cast = jax.tree_util.tree_map(
                lambda x: x.astype(dtype) if np.issubdtype(x.dtype, np.floating) else x, scn)
            m, _ = simulate(p, cast, model, sim)
            m = {k: np.atleast_1d(np.asarray(v)) for k, v in vars(m).items()}

        def median(x):
            return float(np.nanmedian(x)) if np.isfinite(x).any() else math.nan

        for case, sel in zip(CASES, groups, strict=True):
            rows.append({
                "check": label, "case": case, "runs": int(m["success"][sel].size),
                "successes": int(m["success"][sel].sum()),
                "time_to_target": median(m["time_to_target"][sel]),
                "first_turn_time": median(m["first_turn_time"][sel]),
                "first_turn_left": int((m["first_turn_direction"][sel] == 1).sum()),
                "first_leftward_time": median(m["first_leftward_time"][sel]),
                "leftward_at_direction_time": int((np.abs(m["motion_direction"][sel])
                                                   >= 180.0 - float(p.metric.left_cone)).sum()),
                "connected_kept": int((m["connectivity_after_formed"][sel]
                                       >= CONNECTED_KEPT).sum()),
                "connectivity_after_formed": median(m["connectivity_after_formed"][sel]),
                "clockwise": int((m["swept_angle"][sel] < 0).sum()),
                "formation_error": median(m["formation_error"][sel]),
                "max_speed": float(np.max(m["max_speed"][sel])),
            })

    pair = S.stack([S.PAPER_CASES[c]() for c in CASES])
    for label, dt, steps, integ, dtype in [
        (f"dt = {dt0:g} (calibration)", dt0, n_steps, "semi_implicit_euler", "float32"),
        (f"dt = {dt0 / 2:g}", dt0 / 2, 2 * n_steps, "semi_implicit_euler", "float32"),
        (f"dt = {dt0 * 2:g}", dt0 * 2, n_steps // 2, "semi_implicit_euler", "float32"),
        (f"RK4, dt = {dt0:g}", dt0, n_steps, "rk4", "float32"),
        (f"float64, dt = {dt0:g}", dt0, n_steps, "semi_implicit_euler", "float64"),
    ]:
        run(label, dataclasses.replace(params, sim=dataclasses.replace(params.sim, dt=dt)), pair,
            SimOptions(n_steps=steps, integrator=integ), [slice(0, 1), slice(1, 2)], dtype)
    perturbed = perturbed_cases(copies, jitter, seed)
    run(f"perturbed starts (+-{jitter:g}, {copies} each)", params, perturbed,
        SimOptions(n_steps=n_steps), [slice(0, copies), slice(copies, 2 * copies)])
    return pd.DataFrame(rows)


def unmatched(row: pd.Series, params: Params, left: str = "turn") -> list[str]:
    """Plain statements of what the chosen combination does not match, from its numbers:
    the criteria of :func:`criteria` ``(left)``, then the other reading of "left"."""
    from swarm_jax import scenarios as S

    out = [f"not met in every start ({row[c]:.0%} of them): {desc}"
           for c, desc in criteria(left) if row[c] < 1]
    for other, (c, desc, _) in LEFT.items():
        if other != left and row[c] < 1:
            out.append(f"under the other reading of 'left' ({other}), not met in every start "
                       f"({row[c]:.0%} of them): {desc}")
    ralpha = float(params.gains.r_alpha)
    scn = S.PAPER_CASES["paper_u_trap"]()
    x, y = np.asarray(scn.robot_x), np.asarray(scn.robot_y)
    d = np.hypot(x[:, None] - x[None], y[:, None] - y[None])
    close = [(i + 1, j + 1, d[i, j]) for i, j in zip(*np.triu_indices(len(x), 1), strict=True)
             if d[i, j] <= ralpha]
    if close:
        pairs = ", ".join(f"robots {i} and {j} ({dd:.1f} apart)" for i, j, dd in close)
        out.append(f"paper_u_trap: links begin at t = {float(row['u_links_time']):g} s, not "
                   f"at the paper's t = 80 s: {pairs} start within r_alpha = {ralpha:g}")
    t = float(row["u_time_to_target"])
    if math.isfinite(t) and abs(t - 270) > 10:
        out.append(f"paper_u_trap: reached at t = {t:.1f} s (median over the starts), "
                   "paper 270 s")
    t = float(row["w_first_turn_time"])
    if math.isfinite(t) and abs(t - 120) > 10:
        out.append(f"paper_wall: first large turn at t = {t:.1f} s (median), paper 120 s")
    return out


def paper_text(case: str) -> str:
    """The paper's description of a case, for figure captions."""
    return {
        "paper_u_trap": ("Paper (Figs. 6-7): links form around t = 80 s, the swarm follows the "
                         "clockwise direction around the U, escapes without breaking the "
                         "formation, reaches the target at t = 270 s; neighbour distances "
                         "constant."),
        "paper_wall": ("Paper (Fig. 8): the swarm turns towards the left of the wall "
                       "(counter-clockwise) at t = 120 s and reaches the target with the "
                       "formation intact."),
    }[case]


def on_edge(study, row: pd.Series) -> list[str]:
    """The axes of ``study`` on which ``row`` lies at the end of the grid (the optimum may lie
    beyond; an infinite limit and an axis holding 0 do not count)."""
    edge = []
    for a in study.space.axes:
        vals = sorted(float(v) for v in a.grid_values())
        v = float(row[a.name])
        if len(vals) > 1 and min(vals) > 0 and math.isfinite(v) and v in (vals[0], vals[-1]):
            edge.append(a.name)
    return edge


def refine_study(study, ranked: pd.DataFrame, tolerance: float, max_readings: int = 6,
                 num: int = 5, stage: int = 1):
    """The second stage: the readings of the :func:`contenders` (at most ``max_readings``, in
    the winner's order: fewest departures, then score), on a finer grid round the best row's
    parameters (:func:`refined_values` on every axis of the coarse study). A
    :class:`swarm_jax.sweep.Study` of its own (its id differs)."""
    from swarm_jax.space import Axis, Space

    # the readings that can still win: tied with the best, fewest departures first (the
    # winner's order), not the best scores first, which would drop the least departing
    near = contenders(ranked, tolerance)
    names = list(dict.fromkeys(near["reading"]))[:max_readings]
    best = near.sort_values("rank").iloc[0]  # the best score: the refined grid is centred on it
    axes = tuple(Axis(a.name, values=tuple(refined_values(
        [float(v) for v in a.grid_values()], float(best[a.name]), num)))
        for a in study.space.axes)
    space = Space(axes=axes, constraints=("gains.r_alpha > gains.r0",))
    readings = tuple(r for r in study.readings if r.name in names)
    definition = {**study.definition, "stage": f"refine{stage}",
                  "refine": {"axes": {a.name: list(a.values) for a in axes},
                             "readings": names}}
    base_name = study.name.split("_refine")[0]
    return dataclasses.replace(study, name=f"{base_name}_refine{stage}", space=space,
                               readings=readings, definition=definition)
