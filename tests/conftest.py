import atexit
import os
import shutil
import tempfile

# Tests run on the CPU with two host devices, so sharding paths are exercised too.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

# One persistent compilation cache for the whole test run, so that a program is compiled once
# per run: the first process to import this (pytest, or its controller under xdist) makes a
# fresh directory and names it in SWARM_JAX_COMPILATION_CACHE; the xdist workers and every CLI
# subprocess inherit the variable and share it. A cache the developer named is used instead.
_ENV = "SWARM_JAX_COMPILATION_CACHE"
if _ENV not in os.environ:
    os.environ[_ENV] = tempfile.mkdtemp(prefix="swarm_jax_test_xla_")
    atexit.register(shutil.rmtree, os.environ[_ENV], True)

from swarm_jax import compilation_cache  # noqa: E402 -- after the environment above

compilation_cache.use(os.environ[_ENV])  # in this process too, whatever the entry point
