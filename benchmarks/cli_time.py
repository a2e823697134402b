"""How long an interactive ``swarm-sim`` takes once its programs are in the compilation cache,
against ``swarm-sim --version`` (starting Python and importing the command: the floor).

    python -m benchmarks.cli_time [--rounds 5] [--base REV] [--terminal] [-- OVERRIDE ...]

A fresh compilation cache (a temporary ``SWARM_JAX_COMPILATION_CACHE``) is filled by one run
first; then ``--version`` and the run alternate ``--rounds`` times, each a new process
(``python -m swarm_jax.cli.sim``, this tree's code), so that slow phases of a shared machine
hit both (``--terminal``: each on a pseudo-terminal, through util-linux's ``script``, where
``swarm-sim`` may draw its bar over the simulated time). Prints every round, the median wall
times and their ratio, and the parts of the run it says itself (``done in``: loading and
running its programs; ``wrote ... in``: the stored run and the figures). ``--base REV`` times a
revision extracted with ``git archive`` in the same alternation, its own ``--version`` and run
(with its own cache; the two trees' order alternates from round to round): a change to the
imports moves both.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import ROOT, extract_revision


def _on_a_terminal(cmd: list[str]) -> list[str]:
    """``cmd`` run by ``script`` (util-linux) on a pseudo-terminal, as a user at a terminal runs
    it (``swarm-sim`` then decides whether to draw its bar); the exit status is ``cmd``'s."""
    return ["script", "-qec", shlex.join(cmd), "/dev/null"]


def _timed(cmd: list[str], env: dict, terminal: bool = False) -> tuple[float, str]:
    if terminal:
        cmd = _on_a_terminal(cmd)
    t0 = time.perf_counter()
    # run outside every checkout: ``python -m`` puts the working directory first on the path,
    # which would import the tree found there whatever PYTHONPATH says
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600,
                       cwd=tempfile.gettempdir())
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    return wall, r.stdout


def _parts(stdout: str) -> str:
    done = re.search(r"done in ([\d.]+) s", stdout)
    wrote = re.search(r"wrote .* in ([\d.]+) s", stdout)
    return (f"run {done.group(1) if done else '?'} s, outputs {wrote.group(1) if wrote else '?'}"
            " s")


def _env(tree: Path, cache: Path) -> dict:
    env = {**os.environ, "SWARM_JAX_COMPILATION_CACHE": str(cache)}
    env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    return env


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--base", help="a git revision to time beside this tree")
    ap.add_argument("--terminal", action="store_true",
                    help="run every command on a pseudo-terminal (script), as at a terminal")
    ap.add_argument("overrides", nargs="*", help="swarm-sim overrides (after --)")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error("--rounds must be >= 1")
    with tempfile.TemporaryDirectory(prefix="swarm_jax_cli_time_") as tmp:
        tmp = Path(tmp)
        trees = {"this tree": ROOT}
        if a.base:
            trees = {f"base {a.base}": extract_revision(a.base, tmp / "base"), **trees}
        envs = {name: _env(tree, tmp / f"cache{i}") for i, (name, tree) in
                enumerate(trees.items())}
        sim = [sys.executable, "-m", "swarm_jax.cli.sim"]
        for name, env in envs.items():  # fill each cache
            wall, _ = _timed([*sim, f"hydra.run.dir={tmp / 'fill'}", *a.overrides], env,
                             a.terminal)
            print(f"{name}: first run (compiling into a fresh cache) {wall:.2f} s", flush=True)
        # each tree's own --version (its imports, the floor), then its run
        walls = {k: [] for name in envs for k in (f"{name} --version", name)}
        for r in range(a.rounds):
            line = [f"round {r + 1} (load {os.getloadavg()[0]:.1f})"]
            # the trees' order alternates by round (ABBA...): a run's place after
            # another process is then no one tree's
            order = list(envs.items()) if r % 2 == 0 else list(envs.items())[::-1]
            for name, env in order:
                v, _ = _timed([*sim, "--version"], env, a.terminal)
                w, out = _timed([*sim, f"hydra.run.dir={tmp / f'run{r}'}", *a.overrides], env,
                                a.terminal)
                walls[f"{name} --version"].append(v)
                walls[name].append(w)
                line.append(f"{name}: --version {v:.2f} s, run {w:.2f} s ({_parts(out)})")
            print("; ".join(line), flush=True)
        med = {k: statistics.median(v) for k, v in walls.items()}
        print("median wall: " + ", ".join(f"{k} {v:.2f} s" for k, v in med.items()))
        for name in envs:
            print(f"{name}: a second identical swarm-sim {med[name]:.2f} s = "
                  f"{med[name] / med[f'{name} --version']:.2f}x its swarm-sim --version "
                  f"({med[f'{name} --version']:.2f} s)")

if __name__ == "__main__":
    main()
