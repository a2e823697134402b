"""What a second identical run spends on its program, piece by piece, once the program is in
the persistent compilation cache: the part of ``swarm-sim``'s "loading" no cache can skip.

    python -m benchmarks.warm_load [--rounds 5] [--steps 12000] [--record-every 20]
    python -m benchmarks.warm_load --exported    # the program stored by jax.export instead

Every round is a new process, as a second ``swarm-sim`` is, sharing one compilation cache that
a first process filled. Each times importing ``swarm_jax``, then, for ``simulate``'s rollout
program on the paper's U-trap (``swarm-sim``'s default scene: Table I gains, the paper's
limits, ``--steps`` steps recorded every ``--record-every`` as ``swarm-sim`` records them, the
batch padded to one lane block as ``simulate`` pads it): tracing it (``jit.trace``), lowering
it to StableHLO (``lower``), reading the compiled program back from the cache (``compile``,
checked to be a cache hit) and running it. JAX's persistent cache is keyed by the lowered
program, so the trace and the lowering come before every read. Prints every round and the
medians.

``--exported`` measures what storing the traced program would save (a trial, not what
``swarm-sim`` does): the first process also exports the same rollout (``jax.export``, the
arrays as a flat list in and out) and writes it and its results; each round then reads the
exported program (``jax.export.deserialize``), traces and lowers its call under the project's
compiler options, reads the compiled program from the cache, runs it and checks that every
result equals, bit for bit (``np.array_equal``), that of ``simulate``'s own program, which the
first process ran too. Needs ``flatbuffers`` (the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

from benchmarks.common import ROOT

CHILD = """
import json, os, sys, time
t0 = time.perf_counter()
import jax
from jax import monitoring
from benchmarks.compile_time import rollout_program
from swarm_jax import rollout as R
from swarm_jax.compilation_cache import use_default
t1 = time.perf_counter()
hits = []
monitoring.register_event_listener(
    lambda e, **_: hits.append(e) if e == "/jax/compilation_cache/cache_hits" else None)
use_default()
# swarm-sim's default run: the paper U-trap, Table I, the paper's limits, the dense path
fn, args, b = rollout_program("paper", "auto", int(sys.argv[1]), int(sys.argv[2]))
store, same = sys.argv[3], None


def load(fn, args, dynamic):
    # seconds of tracing, lowering, compiling (a cache hit) and running; the results
    ts = [time.perf_counter()]
    traced = fn.trace(*args)
    ts.append(time.perf_counter())
    lowered = traced.lower()
    ts.append(time.perf_counter())
    compiled = lowered.compile()
    ts.append(time.perf_counter())
    out = jax.block_until_ready(compiled(*dynamic))
    ts.append(time.perf_counter())
    return [b - a for a, b in zip(ts, ts[1:])], out


if store == "-":  # simulate's program as it is
    times, _ = load(fn, args, args[:4])
else:  # the same rollout exported: arrays in and out as flat lists
    import numpy as np
    from jax import export
    p, scn, _, steps, model, sim, _, law = args
    leaves, tree = jax.tree_util.tree_flatten((p, scn))
    if not os.path.exists(os.path.join(store, "program.bin")):
        rollout = R.make_rollout(model, sim, b, law)

        def flat(leaves, n):
            p_, s_ = jax.tree_util.tree_unflatten(tree, leaves)
            return jax.tree_util.tree_leaves(tuple(rollout(p_, s_, None, n)))

        exported = export.export(R.jit(flat))(leaves, steps)
        with open(os.path.join(store, "program.bin"), "wb") as f:
            f.write(exported.serialize())
        # the reference: simulate's own program, its results in the same order
        direct = jax.tree_util.tree_leaves(fn(*args))
        np.savez(os.path.join(store, "results.npz"), *[np.asarray(x) for x in direct])
    t = time.perf_counter()
    with open(os.path.join(store, "program.bin"), "rb") as f:
        exported = export.deserialize(bytearray(f.read()))
    times, out = load(R.jit(exported.call), (leaves, steps), (leaves, steps))
    times[0] += time.perf_counter() - t - sum(times)  # the read counts as tracing
    out = [np.asarray(x) for x in out]
    with np.load(os.path.join(store, "results.npz")) as saved:
        same = all(np.array_equal(saved[f"arr_{i}"], x, equal_nan=True)
                   for i, x in enumerate(out)) and len(saved.files) == len(out)
print(json.dumps({"import": t1 - t0, **dict(zip(("trace", "lower", "cache read", "run"), times)),
                  "hit": len(hits) > 0, "same": same}))
"""

PIECES = ("import", "trace", "lower", "cache read", "run")


def _child(steps: int, record_every: int, env: dict, store: str) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, str(steps), str(record_every), store],
                       env=env, capture_output=True, text=True, timeout=600, cwd=ROOT,
                       check=False)
    if r.returncode != 0:
        raise SystemExit(f"the child failed ({r.returncode}):\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=12000)
    ap.add_argument("--record-every", type=int, default=20)
    ap.add_argument("--exported", action="store_true",
                    help="the program stored by jax.export and read back (a trial)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="swarm_jax_warm_load_") as tmp:
        cache = os.path.join(tmp, "xla")
        store = tmp if a.exported else "-"
        env = dict(os.environ, SWARM_JAX_COMPILATION_CACHE=cache)
        first = _child(a.steps, a.record_every, env, store)
        print(f"first process (compiling into a fresh cache): "
              f"{first['cache read']:.2f} s compiling, {first['run']:.2f} s running")
        rows = []
        for i in range(a.rounds):
            row = _child(a.steps, a.record_every, env, store)
            if not row["hit"]:
                raise SystemExit("the program was not read from the compilation cache")
            if row["same"] is False:
                raise SystemExit("the exported program's results differ from simulate's")
            rows.append(row)
            print(f"round {i + 1} (load {os.getloadavg()[0]:.1f}): "
                  + ", ".join(f"{k} {row[k]:.2f} s" for k in PIECES), flush=True)
    med = {k: statistics.median(r[k] for r in rows) for k in PIECES}
    before = med["trace"] + med["lower"]
    what = "the exported program" if a.exported else "simulate's program"
    if a.exported:
        print("every round's results: the bits of simulate's own program (np.array_equal)")
    print(f"{what}, medians: " + ", ".join(f"{k} {med[k]:.2f} s" for k in PIECES))
    print(f"the program's load: {before + med['cache read']:.2f} s, of which {before:.2f} s "
          f"tracing and lowering (before the cache can be asked) and {med['cache read']:.2f} s "
          f"reading it back; its run {med['run']:.2f} s")
    return med


if __name__ == "__main__":
    main()
