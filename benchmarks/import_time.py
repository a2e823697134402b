"""What starting a command costs before it computes anything: the import time of the
libraries every ``swarm_jax`` process loads, each in a fresh interpreter.

    python -m benchmarks.import_time [--rounds 3] [MODULE ...]

For each module (by default NumPy, ml_dtypes, JAX, Hydra, pandas, Matplotlib's pyplot and
``swarm_jax.cli.sim``) a new ``python -c`` imports what it needs first (``numpy`` before
``ml_dtypes``, so that only the module's own share is timed) and then the module, ``--rounds``
times; prints the median seconds and the installed version. ``ml_dtypes`` is the one to
watch: version 0.7.0 takes about a second here where 0.6.0 takes a hundredth (the reason for
the pin in ``pyproject.toml``).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from importlib import metadata

MODULES = ["numpy", "ml_dtypes", "jax", "hydra", "pandas", "matplotlib.pyplot",
           "swarm_jax.cli.sim"]
#: imported before the timed module, so that its own share is what is timed
BEFORE = {"ml_dtypes": "numpy", "jax": "numpy", "pandas": "numpy",
          "matplotlib.pyplot": "numpy"}
DISTRIBUTION = {"hydra": "hydra-core", "matplotlib.pyplot": "matplotlib",
                "swarm_jax.cli.sim": "swarm_jax"}

CHILD = """
import importlib, sys, time
if sys.argv[2]:
    importlib.import_module(sys.argv[2])
t = time.perf_counter()
importlib.import_module(sys.argv[1])
print(time.perf_counter() - t)
"""


def seconds(module: str) -> float:
    out = subprocess.run([sys.executable, "-c", CHILD, module, BEFORE.get(module, "")],
                         capture_output=True, text=True, check=True).stdout
    return float(out.split()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("modules", nargs="*", default=MODULES)
    a = ap.parse_args(argv)
    for m in a.modules:
        times = [seconds(m) for _ in range(a.rounds)]
        try:
            version = metadata.version(DISTRIBUTION.get(m, m.split(".")[0]))
        except metadata.PackageNotFoundError:
            version = "?"
        print(f"{m:20s} {version:10s} median {statistics.median(times):6.3f} s "
              f"(of {', '.join(f'{t:.3f}' for t in times)})", flush=True)


if __name__ == "__main__":
    main()
