"""A study of more compiled programs than one process could once hold: the calibration grid
with every reading its own program.

    python -m benchmarks.many_programs [--sweep calibration] [--held N] [-- OVERRIDE ...]

Runs ``sweep=calibration`` (144 readings) in this process, the compilation cache off, under a
copy of the paper's law that takes the reading switches static
(``Controller(value_switches=False)``): one program per reading, as every study compiled
before the value switches. Each compiled program keeps about 600 memory maps until JAX's
caches drop it (``python -m benchmarks.memory_maps``), against ``vm.max_map_count`` (65 530 by
default); the engine, which kept every program of a study, stopped on this study in LLVM with
"Cannot allocate memory". It now releases the programs it is done with past
``swarm_jax.sweep.engine.PROGRAMS_HELD`` (``--held`` sets it for the run: ``--held 1000``
keeps them all, as before). Prints each release
with the process's memory maps before and after it, the peak (sampled every 0.5 s), the
programs built and the study's times. Overrides (after
``--``) go to the study's config, e.g. ``sim.n_steps=2000`` for a shorter run (compiling
takes the same time). Linux only (``/proc/self/maps``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from benchmarks.memory_maps import _maps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default="calibration")
    ap.add_argument("--held", type=int, default=0,
                    help="engine.PROGRAMS_HELD for this run (0: the engine's own)")
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args(argv)
    os.environ["SWARM_JAX_COMPILATION_CACHE"] = ""
    os.environ.setdefault("JAX_PLATFORMS", "cpu")

    from swarm_jax import config as C
    from swarm_jax.controller import Controller, paper_law
    from swarm_jax.sweep import Execution, collect, engine, run_study

    study = C.study(C.compose("swarm_sweep", f"sweep={args.sweep}", *args.overrides))
    study = dataclasses.replace(study, controller=Controller("paper_static", paper_law))
    if args.held:
        engine.PROGRAMS_HELD = args.held
    release, peak, done = engine._release_programs, [_maps()], threading.Event()

    def counted_release():
        before = _maps()
        release()
        print(f"release after {engine.PROGRAMS_HELD} programs: {before} -> {_maps()} memory "
              "maps", flush=True)

    def watch():  # the maps come and go within a program's compile: sampled, not at releases
        while not done.wait(0.5):
            peak[0] = max(peak[0], _maps())

    engine._release_programs = counted_release
    threading.Thread(target=watch, daemon=True).start()
    limit = Path("/proc/sys/vm/max_map_count").read_text().strip()
    print(f"{args.sweep}: {len(study.readings)} readings, one program each; vm.max_map_count "
          f"{limit}; memory maps at the start {_maps()}", flush=True)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        manifest = run_study(study, out, Execution(progress=False), log=lambda _: None)
        rows = len(collect(out))
    wall = time.perf_counter() - t0
    done.set()
    t = manifest["timing"][-1]
    print(f"complete: {manifest['complete']}, {rows} rows; {t['programs']} programs built, "
          f"compile {t['compile_seconds']:.1f} s, run {t['run_seconds']:.1f} s, study "
          f"{wall:.1f} s; peak memory maps {peak[0]} (sampled every 0.5 s)", flush=True)
    return 0 if manifest["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
