"""How long a command takes to build a study (its config into points and scenarios) before
anything runs, in a fresh process with the compilation cache warm, against a base revision.

    python -m benchmarks.study_build --base REV [--rounds 3] [--sweeps ci_smoke default]

Each named sweep's study is built by ``swarm_jax.config.study`` in a new process, the two
trees (a ``git archive`` of ``REV`` and this one, each with its own cache, filled by one
build first) taking turns for ``--rounds`` rounds. Prints every round and the medians. The
time is mostly the scenario generators and the small JAX programs that stack and pad the
scenarios, which a new process traces and lowers again even when the cache holds them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.common import ROOT, extract_revision

CHILD = """
import sys, time
from swarm_jax import compilation_cache, config
compilation_cache.use_default()  # SWARM_JAX_COMPILATION_CACHE, as every command does
cfg = config.compose("swarm_sweep", f"sweep={sys.argv[1]}")
t = time.perf_counter()
config.study(cfg)
print(time.perf_counter() - t)
"""


def build(tree: Path, sweep: str, cache: Path) -> float:
    """Seconds ``config.study`` takes for ``sweep`` in a new process of ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "JAX_PLATFORMS": "cpu",
           "SWARM_JAX_COMPILATION_CACHE": str(cache)}
    r = subprocess.run([sys.executable, "-c", CHILD, sweep], env=env, capture_output=True,
                       text=True, cwd=tempfile.gettempdir())
    if r.returncode:
        sys.exit(f"error: {tree}: sweep={sweep}: {r.stderr[-2000:]}")
    return float(r.stdout.split()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="HEAD", help="the revision to compare with")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--sweeps", nargs="+", default=["ci_smoke", "global_sensitivity_ci",
                                                    "default"])
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trees = {a.base: extract_revision(a.base, tmp / "base"), "this tree": ROOT}
        caches = {label: tmp / f"cache_{i}" for i, label in enumerate(trees)}
        for label, tree in trees.items():  # fill each tree's cache
            for s in a.sweeps:
                build(tree, s, caches[label])
        times: dict = {(label, s): [] for label in trees for s in a.sweeps}
        for r in range(a.rounds):
            for label, tree in trees.items():
                got = {s: build(tree, s, caches[label]) for s in a.sweeps}
                for s, t in got.items():
                    times[label, s].append(t)
                print(f"round {r + 1} {label:10s} " + "  ".join(f"{s} {t:.2f} s"
                                                                for s, t in got.items()),
                      flush=True)
        for s in a.sweeps:
            print(f"median {s}: " + ", ".join(
                f"{label} {statistics.median(times[label, s]):.2f} s" for label in trees))
    return 0


if __name__ == "__main__":
    sys.exit(main())
