"""Redraw the calibrated winner's Figs. 6-8 from a calibration's ``contenders.csv``, without
rerunning the calibration study (about 7 min on a 2-core CPU).

    python docs/calibrated_figures.py docs/calibration outputs/figures/calibration_figures

The winner is the first row of ``contenders.csv`` (``swarm-calibrate`` writes it into its run
directory; ``docs/calibration/`` holds the committed one). It is rerun on both paper cases,
recorded, and drawn beside the paper's descriptions as the last stage of ``swarm-calibrate``
does (``swarm_jax.cli.calibrate.figures``): ``fig6_fig7_u_trap.png`` and ``fig8_wall.png`` in
the output directory. ``docs/figures.sh`` copies them to ``docs/img/calibrated_*.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0].replace("``", ""))
    ap.add_argument("calibration", type=Path, help="directory holding contenders.csv")
    ap.add_argument("out", type=Path, help="where to write the two figures")
    ap.add_argument("--steps", type=int, default=12000,
                    help="steps of each run (default 12000: the calibration study's 600 s)")
    args = ap.parse_args(argv)
    from swarm_jax import calibration as K
    from swarm_jax.cli.calibrate import figures
    from swarm_jax.params import Params

    table = args.calibration / "contenders.csv"
    if not table.is_file():
        print(f"error: {table} does not exist", file=sys.stderr)
        return 2
    best = pd.read_csv(table).iloc[0]
    model, params = K.model_of(best), K.params_of(best, Params())
    print(f"winner: {K.describe(best)}")
    args.out.mkdir(parents=True, exist_ok=True)
    figures(model, params, args.out, args.steps)
    for name in ("fig6_fig7_u_trap.png", "fig8_wall.png"):
        print(args.out / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
