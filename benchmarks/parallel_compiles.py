"""Compiling a study's programs one after another against several at once in threads, the
way the sweep engine builds them ahead (``swarm_jax/sweep/building.py``).

    python -m benchmarks.parallel_compiles [--programs 6] [--threads 2] [--rounds 2]

Takes the first ``--programs`` distinct programs of the interpretation study (its chunk
programs, one device, the compilation cache off) and, in a fresh process per try, lowers and
compiles them serially and with ``--threads`` threads, alternating ``--rounds`` times. Prints
each try's wall and CPU seconds: CPU over wall is how many cores the compiles kept busy.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

CHILD = """
import sys, time
from concurrent.futures import ThreadPoolExecutor
import jax, jax.numpy as jnp
from swarm_jax import config as C
from swarm_jax.params import as_arrays
from swarm_jax.sweep.program import _chunk_program, _neighbour_sim, program_reading
threads, k = int(sys.argv[1]), int(sys.argv[2])
study = C.study(C.compose("swarm_sweep", "sweep=interpretations"))
points, _ = study.space.points(study.base)
dtype = study.scenarios.batch.robot_x.dtype
pts = {n: jnp.asarray(v, dtype) for n, v in points.items()}
seen, jobs = set(), []
for r, rd in enumerate(study.readings):
    key, values = program_reading(rd.model, study.controller)
    values = None if values is None else as_arrays(values, dtype)
    base = as_arrays(study.reading_params[r], dtype)
    sim = _neighbour_sim(study.sim, study.scenarios.batch, base, pts).program()
    if (key, sim) in seen:
        continue
    seen.add((key, sim))
    fn, _, bat = _chunk_program(key, sim, tuple(points), tuple(jax.devices()[:1]),
                                study.controller, study.scenarios.batching)
    idx = jax.device_put(jnp.zeros(study.scenarios.lanes, jnp.int32), bat)
    jobs.append(lambda fn=fn, base=base, values=values, idx=idx: fn.lower(
        base, pts, study.scenarios.batch, idx, idx, study.own, values,
        study.sim.horizon()).compile())
jobs = jobs[:k]
t0, c0 = time.perf_counter(), time.process_time()
if threads <= 1:
    for j in jobs:
        j()
else:
    with ThreadPoolExecutor(threads) as ex:
        list(ex.map(lambda j: j(), jobs))
print(len(jobs), time.perf_counter() - t0, time.process_time() - c0)
"""


def _try(threads: int, programs: int) -> tuple[int, float, float]:
    env = {**os.environ, "SWARM_JAX_COMPILATION_CACHE": "", "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-c", CHILD, str(threads), str(programs)],
                         capture_output=True, text=True, env=env, check=True).stdout
    n, wall, cpu = out.split()[-3:]
    return int(n), float(wall), float(cpu)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--programs", type=int, default=6)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args(argv)
    walls: dict[str, list[float]] = {"serial": [], "threads": []}
    for i in range(a.rounds):
        for name, t in (("serial", 1), ("threads", a.threads))[:: 1 if i % 2 == 0 else -1]:
            n, wall, cpu = _try(t, a.programs)
            walls[name].append(wall)
            print(f"round {i + 1}: {n} programs, {name:7s} ({t} thread{'s' * (t > 1)}): "
                  f"wall {wall:5.1f} s, CPU {cpu:5.1f} s ({cpu / wall:.2f} cores)", flush=True)
    s, t = (sum(walls[k]) / len(walls[k]) for k in ("serial", "threads"))
    print(f"mean wall: serial {s:.1f} s, {a.threads} threads {t:.1f} s ({s / t:.2f}x)")


if __name__ == "__main__":
    main()
