"""The paper's two cases (Figs. 6-8) run under several readings: :func:`paper_runs` (one
batched rollout per reading), :func:`metrics_table` and :func:`compare_to_paper` (each run
beside what the paper reports, :data:`PAPER_REPORTED`), and :func:`plot_paper_case`
(trajectories and neighbour distances, one column per reading).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from swarm_jax import plots as P
from swarm_jax import scenarios as S
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import DEFAULT_MODEL, PAPER_LITERAL, ModelOptions, Params, SimOptions
from swarm_jax.rollout import simulate

plt = P.plt

#: What the paper reports (Sec. IV); NaN where it gives no number.
PAPER_REPORTED: dict[str, dict[str, float]] = {
    "paper_u_trap": {"reached": 1.0, "formed_time": 80.0, "time_to_target": 270.0,
                     "collisions": 0.0},
    "paper_wall": {"reached": 1.0, "collisions": 0.0},
}

PAPER_CASE_TITLES: dict[str, str] = {
    "paper_u_trap": "Case 1, U-shaped obstacle, clockwise (Figs. 6-7)",
    "paper_wall": "Case 2, wall, counter-clockwise (Fig. 8)",
}

TABLE_METRICS: tuple[str, ...] = (
    "reached", "time_to_target", "formed_time", "formation_error", "shape_distortion",
    "connectivity", "min_pair_distance", "collisions", "stalled", "final_distance",
)


@dataclass(frozen=True)
class PaperRun:
    """One recorded run: the scenario, its trajectory (NumPy leaves) and its metrics."""

    case: str
    reading: str
    model: ModelOptions
    scenario: S.Scenario
    trajectory: object
    metrics: dict


def paper_runs(models: Mapping[str, ModelOptions] | None = None,
               cases: Sequence[str] = ("paper_u_trap", "paper_wall"),
               params: Params | None = None, n_steps: int = 12000,
               record_every: int = 20) -> dict[tuple[str, str], PaperRun]:
    """Run every paper case under every reading (one batched rollout per reading).

    ``models``: name -> reading (default ``{"default": DEFAULT_MODEL, "paper_literal":
    PAPER_LITERAL}``); ``cases``: keys of :data:`swarm_jax.scenarios.PAPER_CASES`.
    Returns ``{(case, reading): PaperRun}``.
    """
    import jax

    models = models or {"default": DEFAULT_MODEL, "paper_literal": PAPER_LITERAL}
    params = Params() if params is None else params
    scns = [S.PAPER_CASES[c]() for c in cases]
    batch = S.stack(scns)
    sim = SimOptions(n_steps=n_steps, record_every=record_every)
    out = {}
    for name, model in models.items():
        metrics, traj = simulate(params, batch, model, sim)
        for i, case in enumerate(cases):
            one = jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), traj)
            met = {k: np.asarray(getattr(metrics, k))[i].item() for k in METRIC_NAMES}
            out[(case, name)] = PaperRun(case, name, model, scns[i], one, met)
    return out


def metrics_table(runs: Mapping[tuple[str, str], PaperRun],
                  columns: Sequence[str] = TABLE_METRICS) -> pd.DataFrame:
    """One row per (case, reading), and a row of what the paper reports for each case."""
    rows = []
    for case in dict.fromkeys(c for c, _ in runs):
        for (c, name), run in runs.items():
            if c == case:
                rows.append({"case": case, "reading": name,
                             **{k: float(run.metrics[k]) for k in columns}})
        reported = PAPER_REPORTED.get(case, {})
        rows.append({"case": case, "reading": "paper (reported)",
                     **{k: reported.get(k, np.nan) for k in columns}})
    return pd.DataFrame(rows).set_index(["case", "reading"])


def plot_paper_case(runs: Mapping[tuple[str, str], PaperRun], case: str,
                    params: Params | None = None):
    """Trajectories (top) and neighbour distances (bottom), one column per reading."""
    params = Params() if params is None else params
    g = params.gains
    names = [n for c, n in runs if c == case]
    fig, grid = plt.subplots(2, len(names), figsize=(6.5 * len(names), 10), dpi=100,
                             gridspec_kw={"height_ratios": [1.3, 1]}, squeeze=False)
    for j, name in enumerate(names):
        run = runs[(case, name)]
        P.plot_trajectory(run.scenario, run.trajectory, float(g.r_beta), float(g.r_alpha),
                          title=f"{name}: {_reading_tag(run.model)}", ax=grid[0, j],
                          metrics=run.metrics, rotation=bool(run.model.rotation))
        P.plot_distances(run.scenario, run.trajectory, float(g.r0), float(g.r_alpha),
                         ax=grid[1, j], title=f"{name}: distances between robots (cf. Fig. 7)")
    _frame_scenes(grid[0], [runs[(case, n)] for n in names])
    fig.suptitle(PAPER_CASE_TITLES.get(case, case), fontsize=12)
    fig.tight_layout()
    return fig


def compare_to_paper(runs: Mapping[tuple[str, str], PaperRun]) -> list[str]:
    """One line per run: what it did, beside what the paper reports for its case."""
    lines = []
    for (case, name), run in runs.items():
        m, rep = run.metrics, PAPER_REPORTED.get(case, {})
        got = (f"reached at t = {m['time_to_target']:.0f} s" if m["reached"]
               else f"did not reach (final centroid distance {m['final_distance']:.0f})")
        want = ("reached" + (f" at t = {rep['time_to_target']:.0f} s"
                             if "time_to_target" in rep else "")) if rep.get("reached") else "?"
        formed = (f"formed at t = {m['formed_time']:.0f} s" if np.isfinite(m["formed_time"])
                  else "never formed")
        if "formed_time" in rep:
            formed += f" (paper: {rep['formed_time']:.0f} s)"
        lines.append(f"{case} / {name}: {got} (paper: {want}); {formed}; "
                     f"{int(m['collisions'])} collision episodes (paper: 0); "
                     f"min robot distance {m['min_pair_distance']:.1f}")
    return lines


def _frame_scenes(axes, runs: Sequence[PaperRun], margin: float = 30.0) -> None:
    """The same view on every panel: the scene (obstacles, starts, target) and the paths.
    A swarm that flies far off (a diverging reading) would shrink the scene to a dot: its
    panel keeps the scene's view and says in its title how far the robots went."""
    boxes, far = [], []
    for run in runs:
        scn, tr = run.scenario, run.trajectory
        mask = np.asarray(scn.obstacle_mask, bool)
        xs = np.r_[np.asarray(scn.obstacle_x)[mask], np.asarray(scn.robot_x), float(scn.target_x)]
        ys = np.r_[np.asarray(scn.obstacle_y)[mask], np.asarray(scn.robot_y), float(scn.target_y)]
        px, py = np.asarray(tr.px), np.asarray(tr.py)
        scene = np.array([xs.min(), xs.max(), ys.min(), ys.max()])
        path = np.array([px.min(), px.max(), py.min(), py.max()])
        out = max(scene[0] - path[0], path[1] - scene[1], scene[2] - path[2], path[3] - scene[3])
        far.append(out > 3 * margin)
        if not far[-1]:
            scene = np.r_[min(scene[0], path[0]), max(scene[1], path[1]),
                          min(scene[2], path[2]), max(scene[3], path[3])]
        boxes.append(scene)
    b = np.array(boxes)
    lim = (b[:, 0].min() - margin, b[:, 1].max() + margin, b[:, 2].min() - margin,
           b[:, 3].max() + margin)
    for ax, run, is_far in zip(axes, runs, far, strict=True):
        ax.set_xlim(lim[0], lim[1])
        ax.set_ylim(lim[2], lim[3])
        if is_far:
            reach = np.hypot(np.asarray(run.trajectory.px), np.asarray(run.trajectory.py)).max()
            ax.set_title(ax.get_title() + f"\n(robots leave this view: up to {reach:.3g} length "
                         "units from the origin)", fontsize=9, color="tab:red")


def _reading_tag(model: ModelOptions) -> str:
    """The switches where ``model`` differs from the literal reading."""
    diff = [f"{f.name}={getattr(model, f.name)}" for f in dataclasses.fields(model)
            if getattr(model, f.name) != getattr(PAPER_LITERAL, f.name)]
    return ", ".join(diff) if diff else "every equation as printed"
