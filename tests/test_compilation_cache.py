"""The persistent compilation cache is on by default, in ``$SWARM_JAX_COMPILATION_CACHE``
(``''``: off), and a choice already made (by the user's JAX setting or by
``execution.compilation_cache``) is kept."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.experimental.compilation_cache import compilation_cache as cc

from swarm_jax import compilation_cache as CC
from swarm_jax.errors import SwarmJaxError

KEYS = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs",
        "jax_compilation_cache_max_size")


@pytest.fixture
def fresh(monkeypatch):
    """No cache chosen yet in this process (as at start-up); the test run's own cache (the
    conftest's) is put back afterwards."""
    old = {k: getattr(jax.config, k) for k in KEYS}
    monkeypatch.setattr(CC, "_chosen", False)
    jax.config.update("jax_compilation_cache_dir", None)
    cc.reset_cache()
    yield
    for k, v in old.items():
        jax.config.update(k, v)
    cc.reset_cache()


def _entries(d):
    return sorted(p.name for p in d.iterdir() if p.name.startswith("jit_"))


def test_directory_from_the_environment(monkeypatch):
    monkeypatch.delenv(CC.ENV, raising=False)
    assert CC.directory() == CC.DEFAULT_DIRECTORY
    monkeypatch.setenv(CC.ENV, "")
    assert CC.directory() == ""
    monkeypatch.setenv(CC.ENV, "/some/where")
    assert CC.directory() == "/some/where"


def test_default_cache_receives_the_programs_compiled(fresh, monkeypatch, tmp_path):
    monkeypatch.setenv(CC.ENV, str(tmp_path / "xla"))
    CC.use_default()
    assert jax.config.jax_compilation_cache_dir == str(tmp_path / "xla")
    jax.jit(lambda x: jnp.cos(x) * 5.0 - 2.0)(jnp.arange(11.0)).block_until_ready()
    assert any(n.startswith("jit__lambda") for n in _entries(tmp_path / "xla"))


def test_empty_variable_turns_the_cache_off(fresh, monkeypatch, tmp_path):
    monkeypatch.setenv(CC.ENV, "")
    CC.use_default()
    assert jax.config.jax_compilation_cache_dir is None
    # an explicit choice stands: a later default does not turn it back on
    monkeypatch.setenv(CC.ENV, str(tmp_path / "xla"))
    CC.use_default()
    assert jax.config.jax_compilation_cache_dir is None


def test_user_jax_setting_is_kept(fresh, monkeypatch, tmp_path):
    jax.config.update("jax_compilation_cache_dir", str(tmp_path / "mine"))
    monkeypatch.setenv(CC.ENV, str(tmp_path / "ours"))
    CC.use_default()
    assert jax.config.jax_compilation_cache_dir == str(tmp_path / "mine")


def test_use_moves_and_turns_off_the_cache(fresh, tmp_path):
    CC.use(str(tmp_path / "a"))
    jax.jit(lambda x: jnp.tanh(x) * 7.0)(jnp.arange(13.0)).block_until_ready()
    CC.use(str(tmp_path / "b"))  # another directory: the next compile lands there
    jax.jit(lambda x: jnp.tanh(x) * 9.0)(jnp.arange(17.0)).block_until_ready()
    assert _entries(tmp_path / "a") and _entries(tmp_path / "b")
    assert not set(_entries(tmp_path / "a")) & set(_entries(tmp_path / "b"))
    CC.use("")
    assert jax.config.jax_compilation_cache_dir is None


def test_the_cache_is_bounded_least_recently_used_first(fresh, monkeypatch, tmp_path):
    """Three programs of ~0.8 MB each (a baked-in constant) under a 1 MB bound: each new one
    evicts the one before, so one stays and the directory keeps within the bound."""
    monkeypatch.setenv(CC.MAX_ENV, "1")
    CC.use(str(tmp_path / "xla"))
    assert jax.config.jax_compilation_cache_max_size == 2**20
    for k in range(3):
        const = np.random.default_rng(k).standard_normal(200_000).astype(np.float32)
        jax.jit(lambda x, c=const: x * c)(jnp.float32(2.0)).block_until_ready()
    kept = [p for p in (tmp_path / "xla").iterdir() if p.name.endswith("-cache")]
    assert len(kept) == 1
    assert sum(p.stat().st_size for p in kept) <= 2**20


@pytest.mark.parametrize("bad", ["0", "-2", "1.5", "lots"])
def test_a_bound_that_is_not_a_size_is_refused(fresh, monkeypatch, tmp_path, bad):
    monkeypatch.setenv(CC.MAX_ENV, bad)
    with pytest.raises(SwarmJaxError, match=CC.MAX_ENV):
        CC.use(str(tmp_path / "xla"))
    assert jax.config.jax_compilation_cache_dir is None  # nothing was changed


def test_no_bound_by_default_or_on_request(fresh, monkeypatch, tmp_path):
    monkeypatch.delenv(CC.MAX_ENV, raising=False)
    CC.use(str(tmp_path / "xla"))
    assert jax.config.jax_compilation_cache_max_size == -1
    monkeypatch.setenv(CC.MAX_ENV, "-1")
    CC.use(str(tmp_path / "xla2"))
    assert jax.config.jax_compilation_cache_max_size == -1


def test_a_cache_filled_without_a_bound_is_bounded_without_errors(fresh, monkeypatch, tmp_path,
                                                                  recwarn):
    """Programs cached with no bound have no access times; bounding that cache stamps them,
    so that JAX's eviction does not fail (it warned on every write and cached nothing)."""
    monkeypatch.setenv(CC.MAX_ENV, "-1")
    CC.use(str(tmp_path / "xla"))
    jax.jit(lambda x: jnp.sin(x) * 3.0)(jnp.arange(5.0)).block_until_ready()
    assert not list((tmp_path / "xla").glob("*-atime"))
    monkeypatch.setenv(CC.MAX_ENV, "64")
    CC.use(str(tmp_path / "xla"))
    jax.jit(lambda x: jnp.sin(x) * 4.0)(jnp.arange(7.0)).block_until_ready()
    cached = sorted(p.name.removesuffix("-cache") for p in (tmp_path / "xla").glob("*-cache"))
    stamped = sorted(p.name.removesuffix("-atime") for p in (tmp_path / "xla").glob("*-atime"))
    assert len(cached) >= 2 and cached == stamped
    assert not [w for w in recwarn if "compilation cache" in str(w.message)]
