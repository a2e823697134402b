"""Does this tree's rollout give a revision's bits? Scene by scene, layout by layout, on the
dense pairs and on the neighbour lists.

    python -m benchmarks.same_bits --base REV [--sizes paper 9:48 16:24] [--steps 200]
        [--batching minor_axis per_variant] [--neighbours dense cells]

For a change meant to leave every number as it was (a faster compile, another layout of the
same arithmetic), beside the study tables ``benchmarks.study_programs --run ... --base REV``
compares: those are the paper's scenes on the lane layout, these reach the large scenes, the
one-variant-at-a-time layout and the neighbour path. Each tree runs in a child process
(``PYTHONPATH``: the revision's ``swarm_jax``, extracted with ``git archive``, or this
tree's), the compilation cache off; every case is ``simulate`` of ``benchmarks.compile_time``'s
scene (``N:M``: two clutter scenes of N robots among M obstacles; ``paper``: the U-trap),
``--steps`` steps, metrics every 10, the final state recorded; every leaf of the metrics and
the trajectory is compared with ``np.array_equal`` (NaN equal to NaN). Prints one line per
case and exits 1 when any leaf differs.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, extract_revision

CHILD = """
import sys
import jax
import numpy as np
jax.config.update("jax_enable_compilation_cache", False)
import swarm_jax as sj
from benchmarks.compile_time import scene
out, steps, cases = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
arrays = {}
for case in cases:
    size, batching, neighbours = case.split("/")
    sim = sj.SimOptions(n_steps=steps, metric_every=10, record_every=steps,
                        neighbours=neighbours)
    m, traj = sj.simulate(sj.Params(), scene(size), sj.DEFAULT_MODEL, sim, batching=batching)
    for i, leaf in enumerate(jax.tree_util.tree_leaves((m, traj))):
        arrays[f"{case}|{i}"] = np.asarray(leaf)
    print(case, flush=True)
np.savez(out, **arrays)
"""


def run_tree(tree: Path, out: Path, steps: int, cases: list[str]) -> dict:
    """The leaves of every case computed by the ``swarm_jax`` under ``tree``."""
    env = {**os.environ, "SWARM_JAX_COMPILATION_CACHE": "",
           "PYTHONPATH": os.pathsep.join([str(tree), str(ROOT)])}
    subprocess.run([sys.executable, "-c", CHILD, str(out), str(steps), *cases], env=env,
                   check=True, cwd=tempfile.gettempdir(), stdout=subprocess.DEVNULL)
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the git revision to compare with")
    ap.add_argument("--sizes", nargs="+", default=["paper", "9:48", "16:24"])
    ap.add_argument("--batching", nargs="+", default=["minor_axis", "per_variant"],
                    choices=["minor_axis", "per_variant"])
    ap.add_argument("--neighbours", nargs="+", default=["dense", "cells"],
                    choices=["dense", "cells"])
    ap.add_argument("--steps", type=int, default=200)
    a = ap.parse_args(argv)
    if a.steps < 10 or a.steps % 10:
        ap.error("--steps must be a positive multiple of 10")
    cases = [f"{s}/{b}/{nb}" for s in a.sizes for b in a.batching for nb in a.neighbours]
    with tempfile.TemporaryDirectory(prefix="swarm_jax_same_bits_") as tmp:
        tmp = Path(tmp)
        base = run_tree(extract_revision(a.base, tmp / "base"), tmp / "base.npz", a.steps,
                        cases)
        this = run_tree(ROOT, tmp / "this.npz", a.steps, cases)
    differ = 0
    for case in cases:
        keys = sorted(k for k in base if k.split("|")[0] == case)
        bad = [k for k in keys if k not in this
               or not np.array_equal(base[k], this[k], equal_nan=base[k].dtype.kind in "fc")]
        differ += bool(bad)
        print(f"{case}: {len(keys)} leaves, " + (
            "the same bits" if not bad else f"{len(bad)} differ (leaves "
            f"{', '.join(k.split('|')[1] for k in bad)})"))
    print(f"{len(cases) - differ} of {len(cases)} cases give {a.base}'s bits")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
