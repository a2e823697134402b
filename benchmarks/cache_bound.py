"""What bounding the persistent compilation cache costs: JAX's LRU eviction scans the cache
directory on every write.

    python benchmarks/cache_bound.py -1      # unbounded (the default)
    python benchmarks/cache_bound.py 2048    # bounded at 2 048 MB

Fills a fresh cache directory with 3 000 stand-in entries (20 kB each, with access times, as
a cache that has seen a test run), then compiles and stores 150 small programs and prints the
time they took.
"""

import os
import pathlib
import sys
import tempfile
import time


def main(bound: str) -> None:
    d = pathlib.Path(tempfile.mkdtemp())
    for i in range(3000):
        (d / f"jit_x{i}-cache").write_bytes(b"0" * 20000)
        (d / f"jit_x{i}-atime").write_bytes(time.time_ns().to_bytes(8, "little"))
    os.environ["SWARM_JAX_COMPILATION_CACHE_MAX_MB"] = bound
    from swarm_jax import compilation_cache as CC

    CC.use(str(d))
    import jax
    import jax.numpy as jnp

    t0 = time.perf_counter()
    for k in range(150):
        jax.jit(lambda x, k=k: x * k + 1.0)(jnp.float32(1)).block_until_ready()
    print(f"bound {bound} MB: {time.perf_counter() - t0:.2f} s for 150 programs "
          f"with 3 000 cached")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "-1")
