"""The walk of a gain from ``swarm-sweep`` to the force law, measured: which modules of
``swarm_jax`` handle it, and where it crosses between :class:`swarm_jax.params.Params` and
dotted-name dicts (``flat_params``: Params -> dict; ``replace_flat``: dict -> Params).

    python -m benchmarks.gain_walk [--base REV] [--target DIR]

Runs ``swarm-sweep sweep=ci_smoke`` (``gains.c1`` and ``gains.c2`` swept, 100 steps) in its
own process under a profile hook, from the working tree (or ``--target DIR``) and, with
``--base``, from a ``git archive`` of ``REV``. A module counts when one of its functions is
called with, or returns, something holding ``gains.c1``: the config (a ``DictConfig``
with a ``gains`` node), a ``Space`` or ``Study``, a ``Params`` or ``Gains``, a dict or tuple
of dotted names holding ``gains.c1``. Compiles one small program (tens of seconds).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.common import ROOT, extract_revision

CHILD = r"""
import collections, json, os, sys, tempfile
from pathlib import Path
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig
import swarm_jax
from swarm_jax import config as C
from swarm_jax.params import Gains, Params
from swarm_jax.space import Space
from swarm_jax.sweep import Study
from swarm_jax.cli import sweep as cli

PKG = os.path.dirname(swarm_jax.__file__) + os.sep
NAME = "gains.c1"

def holds(x, depth=0):
    if isinstance(x, (Params, Gains, Study)):
        return True
    if isinstance(x, Space):
        return any(a.name == NAME for a in x.axes)
    if isinstance(x, DictConfig):
        return "gains" in x
    if isinstance(x, dict):
        return NAME in x
    if isinstance(x, (tuple, list)) and depth < 2 and len(x) < 64:
        pair = len(x) == 2 and isinstance(x[0], str) and x[0] == NAME
        return pair or any(holds(y, depth + 1) for y in x)
    return False

modules = collections.OrderedDict()
crossings = collections.Counter()

def mod(frame):
    return frame.f_code.co_filename[len(PKG):]

def hook(frame, event, arg):
    f = frame.f_code.co_filename
    if not f.startswith(PKG) or event not in ("call", "return"):
        return
    code = frame.f_code
    if event == "call":
        n = code.co_argcount + code.co_kwonlyargcount
        args = [frame.f_locals.get(v) for v in code.co_varnames[:n]]
        if code.co_name in ("flat_params", "replace_flat") and mod(frame) == "params.py":
            caller = frame.f_back
            crossings[f"{code.co_name} from {mod(caller)}:{caller.f_code.co_name}"] += 1
    else:
        args = [arg]
    if any(holds(a) for a in args):
        modules.setdefault(mod(frame), set()).add(code.co_name)

C.register_sweep_configs()
with initialize_config_dir(config_dir=str(C.CONFIG_DIR), version_base="1.3"):
    cfg = compose("swarm_sweep", overrides=["sweep=ci_smoke", "sim.n_steps=100",
                                            "execution.progress=false",
                                            "execution.compilation_cache=''"])
out = Path(tempfile.mkdtemp())
sys.setprofile(hook)
try:
    cli.run(cfg, out)
finally:
    sys.setprofile(None)
print(json.dumps({"modules": {k: sorted(v) for k, v in modules.items()},
                  "crossings": dict(crossings)}))
"""


def walk(tree: Path) -> dict:
    """The modules and crossings of the walk, from the package in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "JAX_PLATFORMS": "cpu"}
    with tempfile.TemporaryDirectory() as cwd:
        r = subprocess.run([sys.executable, "-c", CHILD], cwd=cwd, env=env, capture_output=True,
                           text=True)
    if r.returncode:
        sys.exit(f"error: the walk failed under {tree}:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def show(label: str, w: dict) -> None:
    print(f"{label}: {len(w['modules'])} modules")
    for m, fns in w["modules"].items():
        print(f"  {m}: {', '.join(fns)}")
    print(f"  crossings ({sum(w['crossings'].values())} calls):")
    for k, n in sorted(w["crossings"].items()):
        print(f"    {n:4d} x {k}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", help="git revision to compare against")
    ap.add_argument("--target", type=Path, default=ROOT, help="tree to walk (default: here)")
    a = ap.parse_args(argv)
    if a.base:
        with tempfile.TemporaryDirectory() as tmp:
            show(f"base {a.base}", walk(extract_revision(a.base, Path(tmp))))
    show(f"target {a.target}", walk(a.target.resolve()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
