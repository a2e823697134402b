"""Why the wall case's formation is not whole (Fig. 8): the link graph of a stored run, sample
by sample, and how each robot went round the wall (:mod:`swarm_jax.analysis.wall_formation`).
The numbers of docs/calibration.md:

    swarm-sim scenario=paper_wall sim.record_every=10 hydra.run.dir=outputs/wall
    python docs/wall_formation.py outputs/wall [--figure docs/img/wall_formation.png]

``sim.record_every=10`` records at the rate the metrics sample (0.5 s), so that the link
graph here is the one the metrics saw; at another rate the times have that resolution.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def main() -> None:
    from swarm_jax import store
    from swarm_jax.analysis import wall_formation as W
    from swarm_jax.plots import plt

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path, help="a swarm-sim run directory (trajectory.nc)")
    ap.add_argument("--figure", type=Path, help="also draw the diagnosis into this PNG")
    a = ap.parse_args()
    ds = store.read(a.run_dir / store.TRAJECTORY)
    out = W.formation_diagnosis(ds)
    print(W.formation_report(out))
    if a.figure:
        fig = W.plot_formation(ds, out)
        fig.savefig(a.figure, bbox_inches="tight")
        plt.close(fig)
        print(f"\nfigure: {a.figure}")


if __name__ == "__main__":
    main()
