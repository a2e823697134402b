"""The summary figures the README and docs/calibration.md quote, from the runs of
``docs/figures.sh`` (and of ``swarm-calibrate``):

    python docs/stats.py outputs/figures/default            # the default study, per reading
    python docs/stats.py outputs/figures/calibration --calibration   # the calibration's counts
    python docs/stats.py outputs/r_alpha --r-alpha      # the preset over r_alpha (sweep=r_alpha)
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd


def study(directory: Path) -> pd.DataFrame:
    """Per reading of a study: the fraction of variants reached, counted as a success, with a
    contact, stalled, and the median and largest peak speed."""
    from swarm_jax import results as R

    df = R.load(directory)
    g = df.groupby("reading", sort=False)
    return pd.DataFrame({
        "variants": g.size(),
        "reached": g["reached"].mean(),
        "success": g["success"].mean(),
        "with_contact": g["collisions"].apply(lambda c: (c > 0).mean()),
        "stalled": g["stalled"].mean(),
        "max_speed_median": g["max_speed"].median(),
        "max_speed_max": g["max_speed"].max(),
    })


def calibration(directory: Path) -> dict:
    """The counts of docs/calibration.md, from the ranked first grid (``calibration.csv``):
    under each reading of Fig. 8's "left" (``turn``: the heading turns counter-clockwise,
    ``figure``: moving to the figure's left at 120 s), where the table holds both."""
    from swarm_jax.calibration import CRITERIA, LEFT

    r = pd.read_csv(directory / "calibration.csv")
    crit = [c for c, _ in CRITERIA if c in r.columns]
    all_but_left = (r[crit] == 1).all(axis=1)
    out = {
        "combinations": len(r),
        "meeting every criterion (the table's score)": int((r["failed"] == 0).sum()),
        "meeting all but the wall's left criterion": int(all_but_left.sum()),
        "their readings": int(r.loc[all_but_left, "reading"].nunique()),
    }
    for name, (col, _, _) in LEFT.items():
        if col not in r.columns:
            continue
        left = r[col] == 1
        out[f"'left' read as {name}: meeting every criterion"] = int((all_but_left & left).sum())
        out[f"'left' read as {name}: left from every start"] = int(left.sum())
        out[f"'left' read as {name}: left and reaching from every start"] = int(
            (left & (r["w_success"] == 1)).sum())
    for case in ("u", "w"):
        col = f"{case}_connected"
        if col in r.columns:
            out[f"{case}: formation kept (connected >= 90 % after forming) from every start"] = \
                int((r[col] == 1).sum())
    unlimited = np.isinf(r["sim.v_max"]) & np.isinf(r["sim.u_max"])
    return {
        **out,
        "best score": float(r["score"].min()),
        "unlimited combinations": int(unlimited.sum()),
        "best unlimited score": float(r.loc[unlimited, "score"].min()),
        "unlimited, never above 2x cruise in every start": int(
            (unlimited & (r["u_limited"] == 1) & (r["w_limited"] == 1)).sum()),
    }


#: The r_alpha table's columns per case: (metric, header), from the printed start.
R_ALPHA_COLUMNS = {
    "paper_u_trap": (("time_to_target", "reached (s)"), ("links_time", "links from (s)"),
                     ("formed_time", "connected from (s)"), ("connectivity", "connected (run)"),
                     ("connectivity_after_formed", "connected after forming"),
                     ("formation_error", "formation error"), ("min_pair_distance", "min pair d"),
                     ("swept_angle", "swept (deg)")),
    "paper_wall": (("time_to_target", "reached (s)"), ("links_time", "links from (s)"),
                   ("formed_time", "connected from (s)"), ("connectivity", "connected (run)"),
                   ("connectivity_after_formed", "connected after forming"),
                   ("formation_error", "formation error"), ("min_pair_distance", "min pair d"),
                   ("first_turn_direction", "first turn (+1 left)"),
                   ("first_leftward_time", "moving left from (s)"),
                   ("motion_direction", "direction at 120 s (deg)")),
}


def r_alpha(directory: Path) -> dict[str, pd.DataFrame]:
    """Per paper case, one row per ``r_alpha`` of a ``sweep=r_alpha`` study: the metrics of
    the printed start, and over all of the case's starts (printed and moved) how many reached
    (``success``) and kept the formation connected after forming (>= ``CONNECTED_KEPT``); and
    the link's pull at ``r_alpha`` (eq. 24, the most a link can pull before it breaks)."""
    from swarm_jax import fields as F
    from swarm_jax import results as R
    from swarm_jax.calibration import CONNECTED_KEPT, model_of, params_of

    def pull(row) -> float:
        g = params_of(row).gains
        kd = F.link_kd(g, model_of(row))
        return -float(F.link_magnitude(g.r_alpha, 1.0 / g.r_alpha, kd, g))

    df = R.load(directory)
    out = {}
    for case, cols in R_ALPHA_COLUMNS.items():
        rows = df[df["scenario.family"] == case]
        printed = rows[rows["scenario.name"] == case].set_index("gains.r_alpha").sort_index()
        t = printed[[m for m, _ in cols]].rename(columns=dict(cols))
        t.insert(0, "link pull at r_alpha", [pull(r) for _, r in printed.reset_index().iterrows()])
        g = rows.groupby("gains.r_alpha")
        t["starts"] = g.size()
        t["reached (starts)"] = g["success"].sum().astype(int)
        t["kept (starts)"] = g["connectivity_after_formed"].apply(
            lambda c: int((c >= CONNECTED_KEPT).sum()))
        out[case] = t.rename_axis("r_alpha")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("directory", type=Path)
    ap.add_argument("--calibration", action="store_true")
    ap.add_argument("--r-alpha", action="store_true", dest="r_alpha")
    a = ap.parse_args()
    if a.r_alpha:
        for case, t in r_alpha(a.directory).items():
            print(f"\n{case}\n")
            print(t.to_markdown(floatfmt=".4g"))
    elif a.calibration:
        for k, v in calibration(a.directory).items():
            print(f"{k}: {v:.4g}" if isinstance(v, float) and math.isfinite(v) else f"{k}: {v}")
    else:
        print(study(a.directory).to_markdown(floatfmt=".3g"))


if __name__ == "__main__":
    main()
