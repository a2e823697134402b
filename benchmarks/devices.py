"""One CPU device against two, side by side in one process, and what one device already uses.

    python -m benchmarks.devices [--batch 4096] [--steps 2000] [--rounds 8] [--out F.json]

The host CPU is split into two JAX devices (``--xla_force_host_platform_device_count=2``).
The core case's rollout (``DEFAULT_MODEL``, Euler, metrics on, the project's compiler options)
is compiled twice in that process: once with its inputs on the first device only (a
one-device program), once with them split over both along the batch (the sweep's layout).
Their calls alternate, ``one, two, one, two, ...``, so that slow phases of a shared machine hit
both; the script prints the median and fastest swarm-steps/s of each and their ratios, and
checks that both programs give every variant the same bits (``np.array_equal``).

Then the one-device program runs in a child process pinned to one core
(``os.sched_setaffinity`` before JAX starts): the ratio of the unpinned to the pinned rate is
how much of the second core one device already keeps busy (XLA:CPU runs large loop fusions
on its intra-op threads), which bounds what a second device can add on a 2-core machine.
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


def pinned(batch: int, steps: int, rounds: int) -> dict:
    """The one-device program in this process (which the caller pinned): median and best s."""
    import jax

    params, scn = _inputs(batch)
    compiled = _program(batch, steps).lower(params, scn).compile()
    jax.block_until_ready(compiled(params, scn))
    t = [_timed(lambda: compiled(params, scn)) for _ in range(rounds)]
    return {"median_s": statistics.median(t), "best_s": min(t)}


def side_by_side(batch: int, steps: int, rounds: int) -> dict:
    import jax
    import numpy as np

    from benchmarks.jax_bench import _shard

    devs = jax.devices()
    if len(devs) != 2:
        raise SystemExit(f"needs two CPU devices, JAX started with {len(devs)}")
    params, scn = _inputs(batch)
    one = jax.device_put((params, scn), devs[0])
    two = _shard((params, scn), batch)  # split along the batch, as jax_bench's two-device runs
    fn = _program(batch, steps)
    progs, compile_s = {}, {}
    for name, args in (("one", one), ("two", two)):
        t0 = time.perf_counter()
        progs[name] = fn.lower(*args).compile()
        compile_s[name] = time.perf_counter() - t0
    outs = {name: jax.block_until_ready(progs[name](*a)) for name, a in
            (("one", one), ("two", two))}
    same = all(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True) for a, b in
               zip(jax.tree_util.tree_leaves(outs["one"]),
                   jax.tree_util.tree_leaves(outs["two"]), strict=True))
    t = {"one": [], "two": []}
    for _ in range(rounds):
        t["one"].append(_timed(lambda: progs["one"](*one)))
        t["two"].append(_timed(lambda: progs["two"](*two)))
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
    a = ap.parse_args(argv)
    if a.batch < 2 or a.batch % 2 or a.steps < 10 or a.steps % 10 or a.rounds < 1:
        ap.error("--batch must be even and >= 2, --steps a multiple of 10, --rounds >= 1")
    from benchmarks.common import configure_jax, machine

    if a.pinned_child:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # before JAX starts threads
        configure_jax(devices=1)
        print(json.dumps(pinned(a.batch, a.steps, a.rounds)))
        return
    configure_jax(devices=2)
    res = side_by_side(a.batch, a.steps, a.rounds)
    child = subprocess.run(
        [sys.executable, "-m", "benchmarks.devices", "--pinned-child", "--batch", str(a.batch),
         "--steps", str(a.steps), "--rounds", str(a.rounds)],
        check=True, capture_output=True, text=True)
    pin = json.loads(child.stdout.strip().splitlines()[-1])
    work = a.batch * a.steps
    pin_rate = {"median": work / pin["median_s"], "best": work / pin["best_s"]}
    res.update(pinned_one_core=pin_rate, machine=machine(),
               case={"n_robots": 4, "n_obstacles": 10, "batch": a.batch, "steps": a.steps})
    r = res["rate"]
    print(f"core case, {a.batch} variants x {a.steps} steps, {a.rounds} alternating rounds "
          f"(swarm-steps/s, median / fastest):")
    print(f"  one device:            {r['one']['median']:.3g} / {r['one']['best']:.3g}"
          f"   (compile {res['compile_s']['one']:.1f} s)")
    print(f"  two devices:           {r['two']['median']:.3g} / {r['two']['best']:.3g}"
          f"   (compile {res['compile_s']['two']:.1f} s)")
    print(f"  two / one:             {res['ratio_median']:.2f}x / {res['ratio_best']:.2f}x")
    print(f"  one device, one core:  {pin_rate['median']:.3g} / {pin_rate['best']:.3g}"
          f"   (a child process pinned to one core)")
    print(f"  one device unpinned / pinned: {r['one']['median'] / pin_rate['median']:.2f}x"
          f" / {r['one']['best'] / pin_rate['best']:.2f}x (of the second core, what one device "
          "already uses)")
    print(f"  same bits on one and two devices: {res['same_bits']}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1)
    if not res["same_bits"]:
        raise SystemExit("one and two devices gave different bits")


if __name__ == "__main__":
    main()
