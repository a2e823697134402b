"""Every XLA program a study compiles, by function name: while it is built, and while it runs.

    python -m benchmarks.run_programs [--sweep ci_smoke] [-- OVERRIDE ...]

The named sweep's study is built (``swarm_jax.config.study``) and then run
(``swarm_jax.sweep.run_study``, into a temporary directory) in this process with the
compilation cache off, so that every program is compiled and counted (JAX's
``backend_compile_duration`` events). Prints the programs of each phase by name, with the
place in ``swarm_jax`` that asked for the first of each. What a study should compile: its
scenario generators while it is built, and one chunk program per program reading
(:func:`swarm_jax.sweep.program.program_reading`) while it runs; anything else is host data
taking a detour through a conversion program. The overrides shorten the run (the horizon
changes no program): ``-- sim.n_steps=20``, the default.
"""

from __future__ import annotations

import argparse
import collections
import os
import tempfile
import traceback


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default="ci_smoke")
    ap.add_argument("overrides", nargs="*", default=["sim.n_steps=20", "sim.metric_every=10"])
    a = ap.parse_args(argv)
    os.environ["SWARM_JAX_COMPILATION_CACHE"] = ""  # compile every program
    from benchmarks.common import configure_jax

    configure_jax(devices=2)
    import jax
    from jax import monitoring

    from swarm_jax import config as C
    from swarm_jax.sweep import Execution, run_study

    jax.config.update("jax_enable_compilation_cache", False)
    phase = {"now": "build"}
    counts: dict = {"build": collections.Counter(), "run": collections.Counter()}
    where: dict = {}

    def on(event, duration, **kw):
        if event != "/jax/core/compile/backend_compile_duration":
            return
        name = kw.get("fun_name", "?")
        counts[phase["now"]][name] += 1
        if (phase["now"], name) not in where:
            ours = [f for f in traceback.extract_stack() if "/swarm_jax/" in f.filename]
            where[phase["now"], name] = (f"{ours[-1].filename.split('/swarm_jax/')[-1]}:"
                                         f"{ours[-1].lineno}" if ours else "?")

    monitoring.register_event_duration_secs_listener(on)
    study = C.study(C.compose("swarm_sweep", f"sweep={a.sweep}", *a.overrides))
    phase["now"] = "run"
    with tempfile.TemporaryDirectory() as d:
        run_study(study, d, Execution(progress=False), log=lambda _: None)
    for p in ("build", "run"):
        c = counts[p]
        print(f"{a.sweep}, {p}: {sum(c.values())} programs")
        for name, n in c.most_common():
            print(f"  {n:3d} {name:40s} first from swarm_jax/{where[p, name]}")


if __name__ == "__main__":
    main()
