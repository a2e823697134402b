"""JAX's persistent compilation cache, on by default: a program compiled once (by any
``swarm-*`` command, :func:`swarm_jax.rollout.simulate`, a test run) is read back from disk by
the next process that builds it, instead of being compiled again.

The directory is ``$SWARM_JAX_COMPILATION_CACHE`` if that is set (``''``: no persistent cache),
else :data:`DEFAULT_DIRECTORY`. A directory the user gave JAX itself (``JAX_COMPILATION_CACHE_DIR``
or ``jax.config.update("jax_compilation_cache_dir", ...)``) is kept, and so is an explicit
choice made through :func:`use` (``swarm-sweep``'s ``execution.compilation_cache``).

The cache can be bounded: past ``$SWARM_JAX_COMPILATION_CACHE_MAX_MB`` megabytes the least
recently used programs are deleted (JAX's own LRU eviction, ``jax_compilation_cache_max_size``).
It is unbounded by default because that eviction scans the whole directory on every write:
measured on the 2-core CPU, with 3 000 programs cached, 150 small programs took 66.9 s to
compile and store bounded against 9.5 s unbounded (``python benchmarks/cache_bound.py``;
hence :data:`DEFAULT_MAX_MB` ``-1``). A program of the core case takes 0.1-1 MB; the directory
can be deleted at any time.

A cached program is the same executable, so it gives the same bits. Like any compiled code, the
directory is trusted: do not share it with users you do not trust (JAX's warning).
"""

from __future__ import annotations

import os
from pathlib import Path

from swarm_jax.errors import SwarmJaxError

#: The environment variable naming the cache directory (``''`` turns the cache off).
ENV = "SWARM_JAX_COMPILATION_CACHE"
#: The directory used when :data:`ENV` is not set.
DEFAULT_DIRECTORY = "~/.cache/swarm_jax/xla"
#: The environment variable bounding the cache, in megabytes (``-1``: no bound).
MAX_ENV = "SWARM_JAX_COMPILATION_CACHE_MAX_MB"
#: The bound used when :data:`MAX_ENV` is not set: none (see the module's docstring).
DEFAULT_MAX_MB = -1

_chosen = False  # use() was called: the choice stands for the rest of the process


def directory() -> str:
    """The configured directory: ``$SWARM_JAX_COMPILATION_CACHE`` or the default (``''``:
    off)."""
    return os.environ.get(ENV, DEFAULT_DIRECTORY)


def max_bytes() -> int:
    """The cache's bound in bytes from :data:`MAX_ENV` (``-1``: none); a value that is not a
    whole number >= 1 or -1 is refused, naming the variable."""
    raw = os.environ.get(MAX_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_MB if DEFAULT_MAX_MB == -1 else DEFAULT_MAX_MB * 2**20
    try:
        mb = int(raw)
    except ValueError:
        mb = 0
    if mb == -1:
        return -1
    if mb < 1:
        raise SwarmJaxError(f"{MAX_ENV} must be a whole number of megabytes >= 1, or -1 for "
                            f"no bound; got {raw!r}")
    return mb * 2**20


def _stamp_unstamped(d: Path) -> None:
    """Give every program in ``d`` that has no access time the one JAX's eviction reads
    (``KEY-atime``: nanoseconds, 8 bytes little-endian), from its file's modification time.
    A cache filled without a bound (by an earlier version, or by JAX with its default) has
    none, and JAX's eviction would then fail on every write."""
    for entry in d.glob("*-cache"):
        stamp = d / (entry.name.removesuffix("-cache") + "-atime")
        if not stamp.exists():
            try:
                stamp.write_bytes(entry.stat().st_mtime_ns.to_bytes(8, "little"))
            except OSError:  # gone meanwhile, or a read-only cache: JAX reports what fails
                pass


def use(path: str | None) -> None:
    """Turn JAX's persistent compilation cache on in ``path`` (``''`` or ``None``: off), for
    the rest of the process.

    Every program is cached, however fast it compiled: the core chunk function compiles in
    seconds, above JAX's default threshold, but the small ones add up in a short command.
    """
    global _chosen
    limit = max_bytes() if path else -1  # refused before anything changes
    _chosen = True
    import jax

    target = str(Path(path).expanduser()) if path else None
    if target is not None:
        Path(target).mkdir(parents=True, exist_ok=True)
        if limit != -1:
            _stamp_unstamped(Path(target))
    current = jax.config.jax_compilation_cache_dir
    if current == target and jax.config.jax_compilation_cache_max_size == limit:
        return
    jax.config.update("jax_compilation_cache_max_size", limit)
    jax.config.update("jax_compilation_cache_dir", target)
    if target is not None:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    if current is not None:  # JAX opens its cache once: another directory needs a fresh start
        from jax.experimental.compilation_cache import compilation_cache as cc

        cc.reset_cache()


def use_default() -> None:
    """:func:`use` the configured :func:`directory`, unless a cache was chosen already (by
    :func:`use`, or by the user through JAX's own setting). Cheap after the first call."""
    global _chosen
    if _chosen:
        return
    import jax

    if jax.config.jax_compilation_cache_dir is not None:  # the user's own JAX setting
        _chosen = True
        return
    use(directory())
