"""How many programs each named study compiles, and what sharing them saves, in time and bits.

    python -m benchmarks.study_programs
    python -m benchmarks.study_programs --run interpretations --base REV

The first form builds the study of every named sweep (``swarm_jax/conf/sweep/``) and prints its
readings, its distinct readings (one program each while every switch was static) and the
programs it compiles now: readings that differ only in value switches share one
(:data:`swarm_jax.params.VALUE_SWITCHES`, :func:`swarm_jax.sweep.program.program_reading`).

The second runs the study ``--run`` with the compilation cache off in a ``git archive`` of
``REV`` and in this tree, one after the other, each in its own process outside the checkout;
prints each run's programs, its compile, run and wall seconds from its manifest and the
process's peak resident memory; and
compares the two tables with pandas' ``check_exact``, exiting 1 when they differ.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import ROOT, extract_revision

CHILD = """
import json, sys
from hydra import compose, initialize_config_dir
from swarm_jax import config as C
from swarm_jax.sweep.program import program_reading
C.register_sweep_configs()
out = {}
for name in json.loads(sys.argv[1]):
    with initialize_config_dir(config_dir=str(C.CONFIG_DIR), version_base="1.3"):
        s = C.study(compose(config_name="swarm_sweep", overrides=[f"sweep={name}"]))
    out[name] = [len(s.readings), len({r.model for r in s.readings}),
                 len({program_reading(r.model, s.controller)[0] for r in s.readings})]
print(json.dumps(out))
"""


#: ``swarm-sweep`` in a process that reports its peak resident memory as it ends (the
#: commands run their atexit functions before they exit: ``swarm_jax.cli.end_process``).
SWEEP = """
import atexit, resource, runpy, sys
atexit.register(lambda: print("peak_rss_kb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                              file=sys.stderr, flush=True))
runpy.run_module("swarm_jax.cli.sweep", run_name="__main__", alter_sys=True)
"""


def _env(tree: Path, cache: Path | str = "") -> dict:
    return {**os.environ, "PYTHONPATH": str(tree), "JAX_PLATFORMS": "cpu",
            "SWARM_JAX_COMPILATION_CACHE": str(cache)}


def counts() -> None:
    """Print readings, distinct readings and programs of every named sweep."""
    names = sorted(p.stem for p in (ROOT / "swarm_jax" / "conf" / "sweep").glob("*.yaml"))
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(names)], env=_env(ROOT),
                       capture_output=True, text=True, cwd=tempfile.gettempdir())
    if r.returncode:
        sys.exit(r.stderr)
    rows = json.loads(r.stdout.strip().splitlines()[-1])
    print(f"{'sweep':28s} {'readings':>8s} {'distinct':>8s} {'programs':>8s}")
    for name, (n, distinct, programs) in rows.items():
        print(f"{name:28s} {n:8d} {distinct:8d} {programs:8d}")


def run(tree: Path, sweep: str, out: Path, overrides: list[str],
        cache: Path | str = "") -> dict:
    """Run ``swarm-sweep sweep=SWEEP`` from ``tree`` into ``out`` with the compilation cache
    ``cache`` (``''``: off); its manifest's timing."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", SWEEP, f"sweep={sweep}",
                        f"hydra.run.dir={out}", "execution.progress=false", *overrides],
                       env=_env(tree, cache), capture_output=True, text=True, cwd=out.parent)
    wall = time.perf_counter() - t0
    if r.returncode:
        sys.exit(f"error: {tree}: {r.stderr[-2000:]}")
    timing = json.loads((out / "manifest.json").read_text())["timing"][-1]
    rss = [line.split()[1] for line in r.stderr.splitlines() if line.startswith("peak_rss_kb")]
    return {"programs": timing["programs"], "compile": timing["compile_seconds"],
            "read back": timing["programs_from_compilation_cache"],
            "run": timing["run_seconds"], "study wall": timing["wall_seconds"],
            "command": wall, "peak GiB": int(rss[-1]) / 2 ** 20 if rss else float("nan")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", metavar="SWEEP", help="run this named sweep in both trees")
    ap.add_argument("--base", default="HEAD", help="the revision to compare with (--run)")
    ap.add_argument("overrides", nargs="*", help="more overrides for both runs (--run)")
    args = ap.parse_args(argv)
    if not args.run:
        counts()
        return 0
    import pandas as pd

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = extract_revision(args.base, tmp / "base")
        figures, tables = {}, {}
        for label, tree in ((args.base, base), ("this tree", ROOT)):
            out = tmp / f"run_{len(figures)}"
            figures[label] = run(tree, args.run, out, args.overrides)
            tables[label] = pd.read_parquet(out / "results.parquet").sort_values(
                ["reading", "variant"]).reset_index(drop=True)
            f = figures[label]
            print(f"{label:12s} {f['programs']:3d} programs: compile {f['compile']:6.1f} s, "
                  f"run {f['run']:5.1f} s, study {f['study wall']:6.1f} s, "
                  f"command {f['command']:6.1f} s, peak memory {f['peak GiB']:.1f} GiB",
                  flush=True)
    a, b = tables.values()
    try:
        pd.testing.assert_frame_equal(a, b, check_exact=True)
    except AssertionError as e:
        print(f"the tables differ: {str(e).splitlines()[0]}")
        return 1
    print(f"the tables are identical ({len(a)} rows x {len(a.columns)} columns, check_exact)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
