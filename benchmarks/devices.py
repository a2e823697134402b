"""One CPU device against two, side by side in one process, and what one device already uses.

    python -m benchmarks.devices [--batch 4096] [--steps 2000] [--rounds 8] [--out F.json]

The host CPU is split into two JAX devices (``--xla_force_host_platform_device_count=2``).
The core case's rollout (``DEFAULT_MODEL``, Euler, metrics on, the project's compiler options)
is compiled three times in that process: with its inputs on the first device only (a
one-device program); split over both along the batch, one loop per device over its half
(``shard_map``: the sweep's layout); and split so, XLA's partitioner splitting the whole
program (``jit`` with shardings: the sweep's layout before). Their calls alternate, so that
slow phases of a shared machine hit each; the script prints the median and fastest
swarm-steps/s of each and their ratios, and checks that the three give every variant the same
bits (``np.array_equal``).

Then what the machine allows: the one-device program in a child process pinned to one core
(``os.sched_setaffinity`` before JAX starts), alone, and then in two such processes at once,
one per core. The ratio of the unpinned to the pinned rate is how much of the second core one
device already keeps busy (XLA:CPU runs large loop fusions on its intra-op threads); the two
processes' summed rate is what both cores give this program with nothing shared between them,
and its ratio to the one-device rate bounds what two devices can gain over one here.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def _inputs(batch: int):
    from benchmarks.common import inputs
    return inputs(4, 10, batch, "float32")


def _program(batch: int, steps: int):
    from swarm_jax.params import DEFAULT_MODEL, SimOptions
    from swarm_jax.rollout import jit, make_rollout

    return jit(make_rollout(DEFAULT_MODEL, SimOptions(n_steps=steps, metric_every=10),
                            "minor_axis"))


def _timed(fn) -> float:
    import jax

    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def pinned(batch: int, steps: int, rounds: int, start_at: float = 0.0) -> dict:
    """The one-device program in this process (which the caller pinned): median and best s.
    Its timed calls start at ``start_at`` (``time.time()``; 0: at once), so that two such
    processes compute at the same time whatever their compile took."""
    import jax

    params, scn = _inputs(batch)
    compiled = _program(batch, steps).lower(params, scn).compile()
    jax.block_until_ready(compiled(params, scn))
    late = start_at > 0 and time.time() > start_at  # ready after the others began
    time.sleep(max(0.0, start_at - time.time()))
    t = [_timed(lambda: compiled(params, scn)) for _ in range(rounds)]
    return {"median_s": statistics.median(t), "best_s": min(t), "late": late}


def _pinned_children(cores: list[int], batch: int, steps: int, rounds: int) -> list[dict]:
    """The one-device program in one child process per core of ``cores``, at the same time
    (their timed calls start together, 30 s from now: after every child's compile)."""
    start = time.time() + 30.0
    procs = [subprocess.Popen(
        [sys.executable, "-m", "benchmarks.devices", "--pinned-child", "--core", str(c),
         "--start-at", str(start), "--batch", str(batch), "--steps", str(steps),
         "--rounds", str(rounds)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for c in cores]
    out = []
    for p in procs:
        stdout, stderr = p.communicate()
        if p.returncode:
            raise SystemExit(f"a pinned child failed ({p.returncode}):\n{stderr[-2000:]}")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


#: The programs side by side: name -> what it is (printed).
PROGRAMS = {"one": "one device",
            "two": "two devices, a loop per device (shard_map, the sweep's)",
            "two_partitioned": "two devices, XLA's partitioning (the sweep's before)"}


def side_by_side(batch: int, steps: int, rounds: int) -> dict:
    import jax
    import numpy as np
    from jax.sharding import Mesh
    from jax.sharding import PartitionSpec as P

    from benchmarks.jax_bench import _shard
    from swarm_jax.params import DEFAULT_MODEL, SimOptions
    from swarm_jax.rollout import jit, make_rollout

    devs = jax.devices()
    if len(devs) != 2:
        raise SystemExit(f"needs two CPU devices, JAX started with {len(devs)}")
    params, scn = _inputs(batch)
    one = jax.device_put((params, scn), devs[0])
    two = _shard((params, scn), batch)  # split along the batch, as jax_bench's two-device runs
    fn = _program(batch, steps)
    per_device = jit(jax.shard_map(
        make_rollout(DEFAULT_MODEL, SimOptions(n_steps=steps, metric_every=10), "minor_axis"),
        mesh=Mesh(np.asarray(devs), ("batch",)), in_specs=(P("batch"), P("batch")),
        out_specs=P("batch"), check_vma=False))
    made = {"one": (fn, one), "two": (per_device, two), "two_partitioned": (fn, two)}
    progs, compile_s, args = {}, {}, {}
    for name, (f, a) in made.items():
        t0 = time.perf_counter()
        progs[name], args[name] = f.lower(*a).compile(), a
        compile_s[name] = time.perf_counter() - t0
    outs = {name: jax.tree_util.tree_leaves(jax.block_until_ready(progs[name](*args[name])))
            for name in progs}
    same = all(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
               for name in outs for a, b in zip(outs["one"], outs[name], strict=True))
    t = {name: [] for name in progs}
    for _ in range(rounds):
        for name in progs:
            t[name].append(_timed(lambda name=name: progs[name](*args[name])))
    rate = {k: {"median": batch * steps / statistics.median(v), "best": batch * steps / min(v)}
            for k, v in t.items()}
    return {"compile_s": compile_s, "rate": rate, "same_bits": same,
            "ratio_median": rate["two"]["median"] / rate["one"]["median"],
            "ratio_best": rate["two"]["best"] / rate["one"]["best"], "calls_s": t}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    ap.add_argument("--pinned-child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--core", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--start-at", type=float, default=0.0, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.batch < 2 or a.batch % 2 or a.steps < 10 or a.steps % 10 or a.rounds < 1:
        ap.error("--batch must be even and >= 2, --steps a multiple of 10, --rounds >= 1")
    from benchmarks.common import configure_jax, machine

    cores = sorted(os.sched_getaffinity(0))
    if a.pinned_child:
        os.sched_setaffinity(0, {cores[0] if a.core is None else a.core})  # before JAX starts
        configure_jax(devices=1)
        print(json.dumps(pinned(a.batch, a.steps, a.rounds, a.start_at)))
        return
    if len(cores) < 2:
        raise SystemExit(f"needs two cores, this process may use {len(cores)}")
    configure_jax(devices=2)
    res = side_by_side(a.batch, a.steps, a.rounds)
    work = a.batch * a.steps
    rate_of = lambda c: {"median": work / c["median_s"], "best": work / c["best_s"]}  # noqa: E731
    alone = rate_of(_pinned_children(cores[:1], a.batch, a.steps, a.rounds)[0])
    together = _pinned_children(cores[:2], a.batch, a.steps, a.rounds)
    both = {k: sum(rate_of(c)[k] for c in together) for k in ("median", "best")}
    res.update(pinned_one_core=alone, two_pinned_processes=both,
               late=any(c["late"] for c in together), machine=machine(),
               case={"n_robots": 4, "n_obstacles": 10, "batch": a.batch, "steps": a.steps})
    r = res["rate"]
    print(f"core case, {a.batch} variants x {a.steps} steps, {a.rounds} alternating rounds "
          f"(swarm-steps/s, median / fastest):")
    for name, what in PROGRAMS.items():
        print(f"  {what + ':':58s} {r[name]['median']:.3g} / {r[name]['best']:.3g}"
              f"   (compile {res['compile_s'][name]:.1f} s)")
    print(f"  two / one:             {res['ratio_median']:.2f}x / {res['ratio_best']:.2f}x "
          f"(partitioned: {r['two_partitioned']['median'] / r['one']['median']:.2f}x / "
          f"{r['two_partitioned']['best'] / r['one']['best']:.2f}x)")
    print(f"  one device in a process pinned to one core: {alone['median']:.3g} / "
          f"{alone['best']:.3g}; one device unpinned / pinned: "
          f"{r['one']['median'] / alone['median']:.2f}x / {r['one']['best'] / alone['best']:.2f}x"
          " (what one device already takes of the second core)")
    print(f"  two such processes at once, one per core, summed: {both['median']:.3g} / "
          f"{both['best']:.3g} = {both['median'] / alone['median']:.2f}x one core; against one "
          f"device unpinned {both['median'] / r['one']['median']:.2f}x / "
          f"{both['best'] / r['one']['best']:.2f}x (both cores, nothing shared between them)"
          + (" [a process was ready late: the two did not wholly overlap]" if res["late"]
             else ""))
    print(f"  same bits on one and two devices, both ways: {res['same_bits']}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1)
    if not res["same_bits"]:
        raise SystemExit("one and two devices gave different bits")


if __name__ == "__main__":
    main()
