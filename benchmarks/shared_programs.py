"""Studies that differ only in their number of points, scenarios or steps: does the second
compile?

    python -m benchmarks.shared_programs                  # both sequences, against HEAD
    python -m benchmarks.shared_programs --sequence designs --base REV

Each sequence is a few ``swarm-sweep`` runs, one after another in one fresh compilation cache
(as a user's session or a notebook runs them): ``designs`` the CI-sized Saltelli and Morris
designs of the global sensitivity notebook section (48 and 40 points of the same four factors),
``grids`` the CI smoke study, then the same on a 4 x 4 grid (13 points instead of 7), then with
two more random U-traps (6 scenarios instead of 4), ``horizons`` the CI smoke study over its
400 s (8 000 steps), then over 200 s and 600 s (4 000 and 12 000 steps). The sequence runs in
a ``git archive`` of ``REV`` and in this tree, each study in its own process outside the
checkout. Prints, for every study, the programs it compiled and read back from the cache, its
compile seconds and the command's wall time; compares each study's table between the two trees
with pandas' ``check_exact`` and exits 1 when one differs.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from benchmarks.common import ROOT, extract_revision
from benchmarks.study_programs import run

SEQUENCES = {  # each study: its sweep, then more overrides
    "designs": [("global_sensitivity_ci", []), ("global_sensitivity_morris_ci", [])],
    "grids": [("ci_smoke", []),
              ("ci_smoke", ["sweep.space.axes.0.num=4", "sweep.space.axes.1.num=4"]),
              ("ci_smoke", ["sweep.scenarios.1.count=5"])],
    "horizons": [("ci_smoke", []), ("ci_smoke", ["sim.n_steps=4000"]),
                 ("ci_smoke", ["sim.n_steps=12000"])],
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequence", nargs="+", choices=sorted(SEQUENCES),
                    default=sorted(SEQUENCES))
    ap.add_argument("--base", default="HEAD", help="the revision to compare with")
    args = ap.parse_args(argv)
    import pandas as pd

    differ = 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = extract_revision(args.base, tmp / "base")
        for name in args.sequence:
            tables: dict = {}
            for label, tree in ((args.base, base), ("this tree", ROOT)):
                cache = Path(tempfile.mkdtemp(prefix="cache_", dir=tmp))
                total = 0.0
                for i, (sweep, overrides) in enumerate(SEQUENCES[name]):
                    out = tmp / f"{name}_{label == 'this tree'}_{i}"
                    f = run(tree, sweep, out, overrides, cache)
                    total += f["command"]
                    tables.setdefault(i, []).append(pd.read_parquet(out / "results.parquet"))
                    what = " ".join([f"sweep={sweep}", *overrides])
                    print(f"{name:8s} {label:10s} {what:70s} compiled "
                          f"{f['programs'] - f['read back']}, read {f['read back']}: compile "
                          f"{f['compile']:5.1f} s, command {f['command']:5.1f} s "
                          f"(load {os.getloadavg()[0]:.1f})", flush=True)
                print(f"{name:8s} {label:10s} the sequence's commands: {total:5.1f} s", flush=True)
            for i, (a, b) in tables.items():
                try:
                    pd.testing.assert_frame_equal(a, b, check_exact=True)
                except AssertionError as e:
                    differ = 1
                    print(f"{name} study {i}: the tables differ: {str(e).splitlines()[0]}")
                else:
                    print(f"{name} study {i}: the tables are identical ({len(a)} rows x "
                          f"{len(a.columns)} columns, check_exact)")
    return differ


if __name__ == "__main__":
    sys.exit(main())
