"""``swarm-sweep-merge DIR``: combine the shards of a multirun study into one table.

Refuses (status 2, one line) shards of different studies or layouts (shard count, chunk size),
a shard index twice, a missing or incomplete shard, any variant missing or duplicated in the
chunk tables, and damaged files (named). Writes ``DIR/results.parquet``, ``DIR/summary.json``
and ``DIR/heatmap.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swarm_jax.cli import add_version_flag, command, help_text
from swarm_jax.errors import SwarmJaxError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm-sweep-merge", description=help_text(__doc__),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory", type=Path, help="multirun directory holding the shard dirs")
    add_version_flag(ap, "swarm-sweep-merge")
    args = ap.parse_args(argv)
    from swarm_jax import results as R
    from swarm_jax.sweep import read_manifest

    try:
        df = R.merge_shards(args.directory)
        first = read_manifest(R.shard_dirs(args.directory)[0])
    except SwarmJaxError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from swarm_jax.outputs import write_outputs  # matplotlib: only once the merge holds

    write_outputs(args.directory, df, title=first["study"])
    print(f"merged {first['shard']['count']} shards, {len(df)} variants -> "
          f"{args.directory / R.RESULTS}")
    print(R.format_best(R.summarize(df)))
    return 0


#: The ``swarm-sweep-merge`` console script: ``main``, then the process ends (cli.end_process).
script = command(main)

if __name__ == "__main__":
    script()
