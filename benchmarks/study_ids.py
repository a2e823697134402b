"""Do two revisions give the named studies the same ids? A study's id hashes its definition
(``swarm_jax.config.id_definition``), so a change to the config's schemas, defaults or the
rule for which keys enter an id must leave every existing study's id as it was.

    python -m benchmarks.study_ids --base REV [--target DIR]

Each revision builds the studies of :data:`CASES` (every named sweep, the calibration, and the
options added after studies had run: limits, saturation, neighbour lists, dtype, a large
scene) in its own process, from a ``git archive`` of ``REV`` and from the working tree (or
``--target DIR``); the script prints each id, marks those that differ, and exits 1 unless
every id is the same.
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

MAZE = ("+sweep.scenarios=[{name: m, family: maze, maze_cells: [3, 3], maze_cell: 120.0, "
        "n_robots: 4, n_obstacles: 400}]")
#: ``(app config, overrides)`` of the studies compared.
CASES = [
    ("swarm_sweep", []),
    *[("swarm_sweep", [f"sweep={s}"]) for s in (
        "ci_smoke", "interpretations", "calibration", "calibration_formation", "c1_c2_escape",
        "r_alpha", "link_gains_formation", "global_sensitivity_ci",
        "global_sensitivity_morris_ci")],
    ("swarm_sweep", ["limits=none"]),
    ("swarm_sweep", ["sweep=ci_smoke", "limits=none"]),
    ("swarm_sweep", ["sweep=ci_smoke", "sim.saturation=smooth"]),
    ("swarm_sweep", ["sweep=ci_smoke", "sim.neighbours=cells"]),
    ("swarm_sweep", ["sweep=ci_smoke", "sim.neighbours=cells", "sim.neighbour_skin=4.0"]),
    ("swarm_sweep", ["sweep=ci_smoke", "sweep.scenarios=[]", MAZE]),
    ("swarm_sweep", ["sweep=ci_smoke", "sim.dtype=float64"]),  # last: it turns on x64
    ("swarm_calibrate", []),
]

CHILD = """
import json, sys
from hydra import compose, initialize_config_dir
from swarm_jax import config as C
C.register_sweep_configs(); C.register_calibrate_configs()
out = []
for name, ov in json.loads(sys.argv[1]):
    with initialize_config_dir(config_dir=str(C.CONFIG_DIR), version_base="1.3"):
        out.append(C.study(compose(config_name=name, overrides=ov)).study_id)
print(json.dumps(out))
"""


def ids(tree: Path) -> list[str]:
    """The study id of every case of :data:`CASES`, built from the package in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "JAX_PLATFORMS": "cpu"}
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(CASES)], cwd=tree, env=env,
                       capture_output=True, text=True)
    if r.returncode:
        sys.exit(f"error: building the studies failed under {tree}:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", required=True, help="git revision to compare against")
    ap.add_argument("--target", type=Path, default=ROOT, help="tree to test (default: here)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        base, target = ids(extract_revision(a.base, Path(tmp))), ids(a.target.resolve())
    for (name, ov), b, t in zip(CASES, base, target, strict=True):
        print(f"  {'=' if b == t else 'DIFFERENT'} {b} {t if t != b else ''} {name} "
              f"{' '.join(ov)}")
    same = base == target
    print("identical" if same else "DIFFERENT")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
