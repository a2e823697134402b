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


# Where the suite's time goes: with SWARM_JAX_TEST_COMPILES=FILE every test appends one JSON line
# to FILE (each xdist worker to FILE.<worker>): its wall and CPU seconds, its XLA compile seconds
# (cache reads included), the programs it compiled and those read back from the persistent
# cache, by function name. Compiles inside CLI subprocesses are not seen.
# `python -m benchmarks.test_compiles FILE*` sums them.
_COMPILES = os.environ.get("SWARM_JAX_TEST_COMPILES")
if _COMPILES:
    import json
    import time

    import pytest
    from jax import monitoring

    _now = {"compile_s": 0.0, "programs": [], "hits": 0}

    def _on_duration(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            _now["compile_s"] += duration
            _now["programs"].append([kwargs.get("fun_name", "?"), round(duration, 3)])

    def _on_event(event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            _now["hits"] += 1

    monitoring.register_event_duration_secs_listener(_on_duration)
    monitoring.register_event_listener(_on_event)

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _now.update(compile_s=0.0, programs=[], hits=0)
        start, cpu = time.perf_counter(), time.process_time()
        yield
        worker = os.environ.get("PYTEST_XDIST_WORKER")
        path = f"{_COMPILES}.{worker}" if worker else _COMPILES
        with open(path, "a") as f:
            wall = round(time.perf_counter() - start, 3)
            # the CPU seconds of this process (every thread): on a shared machine, wall and
            # compile seconds grow with the load, these much less
            cpu = round(time.process_time() - cpu, 3)
            f.write(json.dumps({"test": item.nodeid, "wall_s": wall, "cpu_s": cpu, **_now})
                    + "\n")
