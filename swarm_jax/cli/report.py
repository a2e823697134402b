"""``swarm-report DIR``: print a study's results as Markdown (the tables in the README).

Without swept axes (the interpretation study): one row per reading and scenario with the outcome
(reached / stalled / not reached), time to target, formation error, minimum distances and
collisions. With swept axes: the best points. An incomplete study is refused (status 2) unless
``--allow-partial``: then the report covers the chunks there are, and says on stderr what is
missing.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from swarm_jax.cli import add_version_flag, command, help_text
from swarm_jax.errors import SwarmJaxError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm-report", description=help_text(__doc__),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory", type=Path,
                    help="a study's run directory, or the multirun directory of its shards")
    ap.add_argument("--best", type=int, default=10, help="rows of best points (swept studies)")
    ap.add_argument("--long", action="store_true",
                    help="one row per reading and scenario instead of one per reading")
    ap.add_argument("--allow-partial", action="store_true",
                    help="report an incomplete study's chunks instead of refusing it")
    add_version_flag(ap, "swarm-report")
    args = ap.parse_args(argv)
    if args.best < 1:
        print(f"error: --best must be >= 1 (rows of best points), got {args.best}",
              file=sys.stderr)
        return 2
    from swarm_jax import results as R

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", R.PartialStudyWarning)
            df = R.load(args.directory, allow_partial=args.allow_partial)
    except SwarmJaxError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for w in caught:
        if issubclass(w.category, R.PartialStudyWarning):
            print(f"warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if df.empty:
        print("error: no chunk of the study is there yet", file=sys.stderr)
        return 2
    if R.swept_columns(df):
        summary = R.summarize(df)
        axes = R.swept_columns(df)
        cols = ["reading", *axes, "escape_rate", "formation_error_mean", "collision_rate",
                "time_to_target_median"]
        print(R.markdown(R.best_points(summary, args.best)[cols], ".3g"))
    else:
        print(R.markdown(R.outcome_table(df) if args.long else R.outcome_pivot(df)))
    return 0


#: The ``swarm-report`` console script: ``main``, then the process ends (cli.end_process).
script = command(main)

if __name__ == "__main__":
    script()
