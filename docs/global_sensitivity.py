"""The figures and tables of docs/sensitivity.md, from the runs of ``docs/figures.sh``:

    swarm-sweep sweep=global_sensitivity hydra.run.dir=outputs/figures/global_sensitivity
    swarm-sweep sweep=global_sensitivity_morris \\
        hydra.run.dir=outputs/figures/global_sensitivity_morris
    python docs/global_sensitivity.py outputs/figures/global_sensitivity \\
        outputs/figures/global_sensitivity_morris

writes ``docs/img/global_sensitivity_sobol.png`` and ``..._morris.png`` and prints the tables
(every scenario, then each scenario family) as Markdown, and where the Saltelli design's escape
rate is low.
"""

from __future__ import annotations

import argparse
from pathlib import Path

IMG = Path(__file__).resolve().parent / "img"


def main(argv=None) -> None:
    from swarm_jax import global_sensitivity as G
    from swarm_jax import results as R

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sobol", type=Path, help="the global_sensitivity study directory")
    ap.add_argument("morris", type=Path, help="the global_sensitivity_morris study directory")
    ap.add_argument("--img", type=Path, default=IMG, help="where the figures go")
    args = ap.parse_args(argv)
    args.img.mkdir(parents=True, exist_ok=True)
    for kind, path, fn, cols in (
            ("sobol", args.sobol, G.sobol_indices, ["S1", "S1_conf", "ST", "ST_conf"]),
            ("morris", args.morris, G.morris_indices, ["mu_star", "mu_star_conf", "mu", "sigma"])):
        df, space = R.load(path), G.design_space(path)
        ind = fn(df, space, by_scenario=True)
        n = ind["n_points"].iloc[0]
        what = (f"Sobol' indices, {n} points (n = {space.n} base samples)" if kind == "sobol"
                else f"Morris screening, {n} points ({space.n} trajectories)")
        n_s = df.groupby(["scenario.name", "scenario.index"]).ngroups
        what += f", {n_s} scenarios"
        G.plot_indices(ind, title=what).savefig(args.img / f"global_sensitivity_{kind}.png")
        print(f"\n{what}\n")
        print(R.markdown(ind[["scenarios", "metric", "factor", *cols]], floatfmt=".3f"))
        if kind == "sobol":
            s = R.summarize(df)
            low = s[s["escape_rate"] < 0.5]
            print(f"\nescape rate: mean {s['escape_rate'].mean():.3f} over {len(s)} points, "
                  f"min {s['escape_rate'].min():.3f}; {(s['escape_rate'] >= 0.8).mean():.0%} of "
                  f"the points escape in >= 80 % of the scenarios; {len(low)} in < 50 %, at "
                  f"c1 <= {low['gains.c1'].max():.3f}, c2 <= {low['gains.c2'].max():.3f}")


if __name__ == "__main__":
    main()
