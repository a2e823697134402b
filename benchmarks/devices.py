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

Then what the machine allows: the one-device program in two child processes pinned one per
core (``os.sched_setaffinity`` before JAX starts), the first computing alone and then both at
once, three times in turn. The ratio of the unpinned one-device rate to the pinned one is how
much of the second core one device already keeps busy (XLA:CPU runs large loop fusions on its
intra-op threads); the two processes' summed rate is what both cores give this program with
nothing shared between them, and its ratio to the one-device rate bounds what two devices can
gain over one here.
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


def _rollout(steps: int):
    """The core case's rollout (not jitted): the one program every variant here runs."""
    from swarm_jax.params import DEFAULT_MODEL, SimOptions
    from swarm_jax.rollout import make_rollout

    return make_rollout(DEFAULT_MODEL, SimOptions(n_steps=steps, metric_every=10), "minor_axis")


def _program(batch: int, steps: int):
    from swarm_jax.rollout import jit

    return jit(_rollout(steps))


def _timed(fn) -> float:
    import jax

    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def pinned(batch: int, steps: int, rounds: int, starts: list[float]) -> dict:
    """The one-device program in this process (which the caller pinned): ``rounds`` timed
    calls from each time of ``starts`` (``time.time()``; none: once, at once), so that two
    such processes compute together or alone at set times whatever their compiles took.
    ``{"median_s": [one per window], "late": ready after the first window began}``."""
    import jax

    params, scn = _inputs(batch)
    compiled = _program(batch, steps).lower(params, scn).compile()
    jax.block_until_ready(compiled(params, scn))
    late = bool(starts) and time.time() > starts[0]
    medians = []
    for start in starts or [0.0]:
        time.sleep(max(0.0, start - time.time()))
        medians.append(statistics.median(_timed(lambda: compiled(params, scn))
                                         for _ in range(rounds)))
    return {"median_s": medians, "late": late}


def alone_and_together(cores: list[int], batch: int, steps: int, rounds: int,
                       call_s: float, windows: int = 3) -> dict:
    """The one-device program in two child processes pinned one per core of ``cores``:
    ``windows`` times the first alone, then both at once, in turn (each window long enough
    for ``rounds`` calls of ``call_s`` pinned to one core, twice over). Returns the rates
    (swarm-steps/s, the median over the windows): ``alone`` (the first process by itself),
    ``together`` (the two processes' rates summed) and whether a child was ready late."""
    span = 2.0 * rounds * call_s + 1.0
    t0 = time.time() + 40.0  # after both children's imports and compiles
    starts = [t0 + i * span for i in range(2 * windows)]  # alone, together, alone, ...
    plans = {cores[0]: starts, cores[1]: starts[1::2]}
    procs = {c: subprocess.Popen(
        [sys.executable, "-m", "benchmarks.devices", "--pinned-child", "--core", str(c),
         "--starts", ",".join(f"{t:.3f}" for t in plan), "--batch", str(batch),
         "--steps", str(steps), "--rounds", str(rounds)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c, plan in plans.items()}
    res = {}
    for c, proc in procs.items():
        stdout, stderr = proc.communicate()
        if proc.returncode:
            raise SystemExit(f"a pinned child failed ({proc.returncode}):\n{stderr[-2000:]}")
        res[c] = json.loads(stdout.strip().splitlines()[-1])
    work = batch * steps
    first, second = res[cores[0]]["median_s"], res[cores[1]]["median_s"]
    alone = [work / t for t in first[0::2]]
    together = [work / a + work / b for a, b in zip(first[1::2], second, strict=True)]
    return {"alone": statistics.median(alone), "together": statistics.median(together),
            "alone_windows": alone, "together_windows": together,
            "late": any(r["late"] for r in res.values())}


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
    from swarm_jax.rollout import jit

    devs = jax.devices()
    if len(devs) != 2:
        raise SystemExit(f"needs two CPU devices, JAX started with {len(devs)}")
    params, scn = _inputs(batch)
    one = jax.device_put((params, scn), devs[0])
    two = _shard((params, scn), batch)  # split along the batch, as jax_bench's two-device runs
    fn = _program(batch, steps)
    per_device = jit(jax.shard_map(_rollout(steps), mesh=Mesh(np.asarray(devs), ("batch",)),
                                   in_specs=(P("batch"), P("batch")), out_specs=P("batch"),
                                   check_vma=False))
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
    # the loops' conditions XLA's partitioning turned into all-reduces across the devices
    all_reduces = progs["two_partitioned"].as_text().count(" all-reduce(")
    return {"compile_s": compile_s, "rate": rate, "same_bits": same, "all_reduces": all_reduces,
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
    ap.add_argument("--starts", default="", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.batch < 2 or a.batch % 2 or a.steps < 10 or a.steps % 10 or a.rounds < 1:
        ap.error("--batch must be even and >= 2, --steps a multiple of 10, --rounds >= 1")
    from benchmarks.common import configure_jax, machine

    cores = sorted(os.sched_getaffinity(0))
    if a.pinned_child:
        os.sched_setaffinity(0, {cores[0] if a.core is None else a.core})  # before JAX starts
        configure_jax(devices=1)
        starts = [float(t) for t in a.starts.split(",")] if a.starts else []
        print(json.dumps(pinned(a.batch, a.steps, a.rounds, starts)))
        return
    if len(cores) < 2:
        raise SystemExit(f"needs two cores, this process may use {len(cores)}")
    configure_jax(devices=2)
    res = side_by_side(a.batch, a.steps, a.rounds)
    # a call pinned to one core takes up to about twice the unpinned one-device call
    call_s = 2.0 * statistics.median(res["calls_s"]["one"])
    cpu = alone_and_together(cores[:2], a.batch, a.steps, a.rounds, call_s)
    alone, both = cpu["alone"], cpu["together"]
    res.update(pinned=cpu, machine=machine(),
               case={"n_robots": 4, "n_obstacles": 10, "batch": a.batch, "steps": a.steps})
    r = res["rate"]
    print(f"core case, {a.batch} variants x {a.steps} steps, {a.rounds} alternating rounds "
          f"(swarm-steps/s, median / fastest):")
    for name, what in PROGRAMS.items():
        print(f"  {what + ':':58s} {r[name]['median']:.3g} / {r[name]['best']:.3g}"
              f"   (compile {res['compile_s'][name]:.1f} s)")
    print(f"  two / one:             {res['ratio_median']:.2f}x / {res['ratio_best']:.2f}x "
          f"(partitioned: {r['two_partitioned']['median'] / r['one']['median']:.2f}x / "
          f"{r['two_partitioned']['best'] / r['one']['best']:.2f}x; its program holds "
          f"{res['all_reduces']} all-reduce(s) across the devices)")
    one = r["one"]["median"]
    print(f"  one device in a process pinned to one core: {alone:.3g}; one device unpinned / "
          f"pinned: {one / alone:.2f}x (what one device already takes of the second core)")
    print(f"  two such processes at once, one per core, summed: {both:.3g} = "
          f"{both / alone:.2f}x one core, {both / one:.2f}x one device unpinned (both cores, "
          "nothing shared between them; medians of 3 windows alone and 3 together, in turn)"
          + (" [a child was ready late: some windows did not overlap]" if cpu["late"] else ""))
    print("  the windows, in turn (alone / together): " + ", ".join(
        f"{x:.3g} / {y:.3g}" for x, y in zip(cpu["alone_windows"], cpu["together_windows"],
                                             strict=True)))
    print(f"  same bits on one and two devices, both ways: {res['same_bits']}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1)
    if not res["same_bits"]:
        raise SystemExit("one and two devices gave different bits")


if __name__ == "__main__":
    main()
