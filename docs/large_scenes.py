"""The large-scene study's maps and tables (docs/large_swarms.md, "A large-scene study").

    swarm-sweep sweep=large_scenes hydra.run.dir=DIR
    python docs/large_scenes.py DIR [--img docs/img] [--copy docs/results/large_scenes]

Reads the study's results table (``swarm_jax.results.load``: its checksum and completeness are
checked) and

* draws ``large_scenes_maps.png``: one column per reading of the shared obstacle term, one row
  per metric (escape rate, formation error, final distance to the target), each cell of
  ``(c1, c2)`` averaged over the study's scenes and both link gains ``k_2j``;
* prints two Markdown tables: per reading and scene family (every point pooled) and per reading
  and ``k_2j`` (every scene pooled): reached, escaped (reached with no contact, within the
  limits), variants with a contact episode, formation error, connectivity, final distance (from
  the start's), the closest robot pair and obstacle clearance, the peak speed and acceleration;
* with ``--copy``, copies the sealed table (``results.parquet`` and its checksum) there, for
  the sensitivity notebook's large-scene section to read in a checkout.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import pandas as pd

from swarm_jax import results as R
from swarm_jax.analysis.sweeps import plot_map
from swarm_jax.plots import plt

#: (column of the per-point table, colour range or None) for each row of the maps.
MAP_METRICS = (("escape_rate", (0.0, 1.0)), ("formation_error_mean", None),
               ("final_distance", None))


def point_summary(df: pd.DataFrame) -> pd.DataFrame:
    """:func:`swarm_jax.results.summarize` with each (reading, point)'s ``final_distance``
    averaged over its scenes."""
    extra = df.groupby(["reading", "point"])["final_distance"].mean().reset_index()
    return R.summarize(df).merge(extra, on=["reading", "point"])


def draw_maps(summary: pd.DataFrame, path: Path) -> None:
    readings = list(dict.fromkeys(summary["reading"]))
    fig, axes = plt.subplots(len(MAP_METRICS), len(readings), dpi=100, squeeze=False,
                             figsize=(7.5 * len(readings), 5.2 * len(MAP_METRICS)))
    for col, reading in enumerate(readings):
        part = summary[summary["reading"] == reading]
        for row, (metric, lim) in enumerate(MAP_METRICS):
            # one colour range per metric over both readings, so that the columns compare
            lo, hi = lim or (summary[metric].min(), summary[metric].max())
            plot_map(part, "gains.c1", "gains.c2", metric, axes[row, col], vmin=lo, vmax=hi,
                     title=f"reading: {reading} (mean over scenes and k_2j)")
    fig.suptitle("sweep=large_scenes: 64 robots, two forests and two mazes, 600 s", fontsize=12)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def outcome_table(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Outcomes pooled over everything but ``by``: counts over variants, other columns means
    (closest approaches the minimum, peaks the maximum)."""
    d = R.with_success(df)
    g = d.groupby(by)
    return pd.DataFrame({
        "variants": g.size(),
        "reached": g["reached"].sum().astype(int),
        "escaped": g[R.SUCCESS].sum().astype(int),
        "with contact": g["collisions"].apply(lambda c: int((c > 0).sum())),
        "formation error": g["formation_error"].mean(),
        "connectivity": g["connectivity"].mean(),
        "final dist.": g["final_distance"].mean(),
        "min pair dist.": g["min_pair_distance"].min(),
        "min clearance": g["min_obstacle_clearance"].min(),
        "max speed": g["max_speed"].max(),
        "max accel.": g["max_accel"].max(),
    }).reset_index()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", help="the study directory of swarm-sweep sweep=large_scenes")
    ap.add_argument("--img", default="docs/img", help="where large_scenes_maps.png goes")
    ap.add_argument("--copy", help="also copy the sealed results table into this directory")
    args = ap.parse_args(argv)
    df = R.load(args.study)  # refuses a missing, damaged or incomplete study by name
    img = Path(args.img)
    img.mkdir(parents=True, exist_ok=True)
    draw_maps(point_summary(df), img / "large_scenes_maps.png")
    df = df.assign(family=df["scenario.name"])
    for by in (["reading", "family"], ["reading", "gains.k_2j"]):
        print(outcome_table(df, by).to_markdown(index=False, floatfmt=".2f"), end="\n\n")
    print(f"maps: {img / 'large_scenes_maps.png'}")
    if args.copy:
        dest = Path(args.copy)
        dest.mkdir(parents=True, exist_ok=True)
        for name in (R.RESULTS, R.RESULTS + ".sha256"):
            shutil.copy2(Path(args.study) / name, dest / name)
        print(f"table: {dest / R.RESULTS}")


if __name__ == "__main__":
    main()
