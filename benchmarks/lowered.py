"""Are two revisions' compiled programs the same? Their lowered StableHLO, compared as text.

    python -m benchmarks.lowered --base REV [--target DIR] [--keep DIR]

A restructuring of the code (modules moved, closures named, carries made named tuples) must
not change what XLA is given. This script runs the two public entry points a user meets, under
each revision, and has JAX write every program it lowers (``jax_dump_ir_to``, StableHLO,
without source locations, so that moved lines do not count):

* ``simulate`` on the paper's U-trap with the default parameters, reading and a recorded
  trajectory (the programs ``swarm-sim``
  runs: the padding, the rollout, the unpadding);
* ``swarm-sweep`` of the default study, one shard of one chunk (the chunk program every
  variant of the main job runs; the shard changes which variants run, not the program);
* the neighbour path on the U-trap: ``simulate`` (semi-implicit Euler, and RK4 with its skin
  guard) and a jitted functional ``step`` of a state from ``init`` (200 steps each: the
  programs of a long run, shorter loops).

Each revision runs in its own process, from a ``git archive`` of ``REV`` (the base) and from
the working tree (the target, or ``--target DIR``), with the persistent compilation cache off.
The programs are matched by their text with the module's name taken out (a jitted function
may be renamed); the script prints how many of each revision's programs the other has, the
first differing line of any that are not shared, and exits 1 unless every program is shared.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.common import ROOT, extract_revision

SIMULATE = """
from swarm_jax import params as P, scenarios as S
from swarm_jax.rollout import simulate
m, _ = simulate(P.Params(), S.paper_u_trap(), sim=P.SimOptions(record_every=20))
print("reached", bool(m.reached))
"""


CELLS = """
import jax
from swarm_jax import neighbours as N, params as P, scenarios as S
from swarm_jax.rollout import simulate
from swarm_jax.swarm import init, make_step
scn, p = S.paper_u_trap(), P.Params()
for integrator in ("semi_implicit_euler", "rk4"):
    sim = P.SimOptions(n_steps=200, record_every=20, neighbours="cells", integrator=integrator)
    m, _ = simulate(p, scn, sim=sim)
sim = N.resolve(P.SimOptions(neighbours="cells", integrator="rk4"), scn, p)
state = jax.jit(lambda p, scn: init(scn, p, sim))(p, scn)
state = jax.jit(make_step(sim=sim))(state, p, scn)
print("reached", bool(m.reached), "steps", int(state.i))
"""


def _sweep_args(out: Path) -> list[str]:
    # the default study has 13 824 variants in chunks of 2 048: shard 0 of 7 is one chunk
    return [sys.executable, "-m", "swarm_jax.cli.sweep", "shard.count=7", "shard.index=0",
            f"hydra.run.dir={out}", "execution.progress=false"]


def _dump(tree: Path, dump: Path, work: Path) -> None:
    """Run the two entry points from ``tree`` with every lowered program written to ``dump``."""
    for name, cmd in (("simulate", [sys.executable, "-c", SIMULATE]),
                      ("sweep", _sweep_args(work / "sweep")),
                      ("cells", [sys.executable, "-c", CELLS])):
        env = {**os.environ, "PYTHONPATH": str(tree), "JAX_DUMP_IR_TO": str(dump / name),
               "JAX_DUMP_IR_MODES": "stablehlo", "JAX_INCLUDE_DEBUG_INFO_IN_DUMPS": "false",
               "SWARM_JAX_COMPILATION_CACHE": "", "JAX_PLATFORMS": "cpu"}
        r = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
        if r.returncode:
            sys.exit(f"error: {name} failed under {tree}:\n{r.stderr[-3000:]}")
        print(f"  {name}: ran ({r.stdout.strip().splitlines()[-1] if r.stdout.strip() else 'ok'})")


SMALL = 2000
_NAME = re.compile(r"^module @[\w.$-]+", re.M)


def programs(dump: Path) -> dict[str, str]:
    """``{digest: text}`` of the dumped programs, the module's own name replaced by ``@m``."""
    out = {}
    for f in sorted(dump.glob("*/*.mlir")):
        text = _NAME.sub("module @m", f.read_text(), count=1)
        name = f"{f.parent.name}/{re.sub(r'^jax_ir[0-9]+_', '', f.stem)}"
        out.setdefault(hashlib.sha256(text.encode()).hexdigest()[:16], (name, text))
    return out


def _first_difference(a: str, b: str) -> str:
    for i, (x, y) in enumerate(zip(a.splitlines(), b.splitlines(), strict=False)):
        if x != y:
            return f"line {i + 1}:\n    - {x.strip()[:200]}\n    + {y.strip()[:200]}"
    return "one is a prefix of the other"


def compare(base: dict, target: dict) -> bool:
    shared = base.keys() & target.keys()
    print(f"programs: base {len(base)}, target {len(target)}, identical {len(shared)}")
    small = 0
    for d in sorted(shared, key=lambda d: base[d][0]):
        if len(base[d][1]) < SMALL:
            small += 1
        else:
            print(f"  = {base[d][0]}  ({len(base[d][1])} characters)")
    if small:
        print(f"  = and {small} small programs (under {SMALL} characters: conversions, slices)")
    only_b, only_t = sorted(base.keys() - shared), sorted(target.keys() - shared)
    for d in only_b:
        print(f"  - only in base: {base[d][0]}")
    for d in only_t:
        print(f"  + only in target: {target[d][0]}")
    for db in only_b:  # the counterpart of the same name, to show where they part
        for dt in only_t:
            if target[dt][0] == base[db][0]:
                print(f"  {base[db][0]}: {_first_difference(base[db][1], target[dt][1])}")
    return not only_b and not only_t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", required=True, help="git revision to compare against")
    ap.add_argument("--target", type=Path, default=ROOT, help="tree to test (default: here)")
    ap.add_argument("--keep", type=Path, help="keep the dumped programs under this folder")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(a.keep) if a.keep else Path(tmp)
        base_tree = extract_revision(a.base, tmp / "base_tree")
        found = {}
        for label, tree in (("base", base_tree), ("target", a.target.resolve())):
            print(f"{label}: {a.base if label == 'base' else tree}")
            dump, work = tmp / f"{label}_ir", tmp / f"{label}_work"
            dump.mkdir(exist_ok=True)
            work.mkdir(exist_ok=True)
            _dump(tree, dump, work)
            found[label] = programs(dump)
        same = compare(found["base"], found["target"])
    print("identical" if same else "DIFFERENT")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
