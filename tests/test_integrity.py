"""Integrity of study directories: shards that must match to merge, ``complete`` only once every
chunk is verified, partial tables only on request, one writer at a time, damaged files named,
and the property that any interruption ends in a refusal or in the uninterrupted table, bit
for bit."""

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pytest

from swarm_jax import config as C
from swarm_jax import results as R
from swarm_jax import sweep as SW
from swarm_jax.cli import merge as merge_cli
from swarm_jax.cli import report as report_cli
from swarm_jax.cli import sweep as sweep_cli
from swarm_jax.sweep import (
    LOCK,
    Execution,
    Layout,
    PartialStudyWarning,
    StudyError,
    collect,
    run_study,
    study_lock,
)
from swarm_jax.sweep.layout import balanced_rows

C.register_sweep_configs()
TINY = ["sweep=ci_smoke", "sim.n_steps=300", "sim.metric_every=10"]
N = 28  # variants of TINY: 7 feasible points x 4 scenarios, one reading


_cfg = partial(C.compose, "swarm_sweep")


@pytest.fixture(scope="module")
def xla_cache(tmp_path_factory):
    """A persistent compilation cache that this process fills and its subprocesses read: the
    programs are compiled once, and every ``swarm-sweep`` started below loads them. The test
    run's own cache (``tests/conftest.py``: every program, however fast it compiled) where
    this process uses one, so that the study's programs another module compiled in this run
    are read back, not compiled again; else a fresh one of this module's."""
    from jax.experimental.compilation_cache import compilation_cache as cc

    from swarm_jax import compilation_cache

    shared = os.environ.get(compilation_cache.ENV)
    if (shared and jax.config.jax_compilation_cache_dir == str(Path(shared).expanduser())
            and jax.config.jax_persistent_cache_min_compile_time_secs == 0.0):
        yield shared
        return
    path = tmp_path_factory.mktemp("xla_cache")
    keys = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs")
    old = {k: getattr(jax.config, k) for k in keys}
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    cc.reset_cache()
    jax.clear_caches()  # programs compiled earlier in this session: compile again, into it
    SW.program._chunk_program.cache_clear()
    yield path
    for k, v in old.items():
        jax.config.update(k, v)
    cc.reset_cache()


@pytest.fixture(scope="module")
def study(xla_cache):
    return C.study(_cfg(*TINY))


@pytest.fixture(scope="module")
def reference(study, tmp_path_factory):
    """The table of one uninterrupted, unsharded run."""
    d = tmp_path_factory.mktemp("reference")
    run_study(study, d, Execution(chunk_size=N, progress=False), log=lambda _: None)
    df = collect(d)
    assert len(df) == N and list(df["variant"]) == list(range(N))
    return df


@pytest.fixture(scope="module")
def complete4(study, reference, tmp_path_factory):
    """A complete study directory run with chunk_size=4 (7 chunks), to copy."""
    d = tmp_path_factory.mktemp("complete4") / "study"
    run_study(study, d, Execution(chunk_size=4, progress=False), log=lambda _: None)
    return d


def _run(study, d, chunk, index=0, count=1, log=None):
    return run_study(study, d, Execution(chunk_size=chunk, shard_index=index,
                                         shard_count=count, progress=False),
                     log=log or (lambda _: None))


def _cli_args(cache, d, *args):
    return [sys.executable, "-m", "swarm_jax.cli.sweep", *TINY, "execution.progress=false",
            f"execution.compilation_cache={cache}", f"hydra.run.dir={d}", *args]


def _cli(cache, d, *args, env=None, timeout=300):
    return subprocess.run(_cli_args(cache, d, *args), capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def _snapshot(d: Path) -> dict:
    """Every file of the study under ``d`` and its bytes (not the lock file: a refused run may
    find a killed writer's lock, take it over, and remove it)."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != LOCK}


def _rows(reference, variants) -> pd.DataFrame:
    return reference[reference["variant"].isin(variants)].reset_index(drop=True)


def _shard_variants(lay: Layout) -> np.ndarray:
    return np.concatenate([lay.variants(k) for _, k in lay.chunks()] or [np.zeros(0, int)])


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


# ------------------------------------------------------------------------------------------
# 1. shards that do not belong together


def test_merge_refuses_mixed_shard_counts_chunk_sizes_and_twins(study, reference, tmp_path,
                                                                capsys):
    root = tmp_path / "multi"
    _run(study, root / "a", 4, 0, 2)
    _run(study, root / "b", 4, 1, 3)  # another shard count: would give 16-19 twice
    with pytest.raises(StudyError, match=r"different layouts .*shard 1 of 3"):
        R.merge_shards(root)
    assert merge_cli.main([str(root)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "different layouts" in err
    assert not (root / R.RESULTS).exists()

    shutil.rmtree(root / "b")
    _run(study, root / "b", 8, 1, 2)  # the same count, another chunk size
    with pytest.raises(StudyError, match=r"different layouts .*chunk_size 8"):
        R.load(root)

    shutil.rmtree(root / "b")
    _copy(root / "a", root / "b")  # shard 0 twice, shard 1 absent
    with pytest.raises(StudyError, match=r"shard 0 appears 2 times \(a, b\)"):
        R.load(root)

    shutil.rmtree(root / "b")
    _run(study, root / "b", 4, 1, 2)
    assert merge_cli.main([str(root)]) == 0
    pd.testing.assert_frame_equal(R.load(root), reference, check_exact=True)
    written = pd.read_parquet(root / R.RESULTS)
    pd.testing.assert_frame_equal(written, reference, check_exact=True)


def test_a_missing_shard_is_named_and_partial_only_on_request(study, reference, tmp_path):
    root = tmp_path / "multi"
    _run(study, root / "s0", 4, 0, 3)
    _run(study, root / "s2", 4, 2, 3)
    with pytest.raises(StudyError, match=r"shards \[1\] of 0..2 absent.*variants missing: "
                                         r"reading 'paper_calibrated': 4-7, 16-19"):
        R.load(root)
    with pytest.warns(PartialStudyWarning, match="shards \\[1\\]"):
        df = R.load(root, allow_partial=True)
    assert "shards [1]" in df.attrs["partial"]
    have = sorted(set(range(N)) - set(range(4, 8)) - set(range(16, 20)))
    pd.testing.assert_frame_equal(df, _rows(reference, have), check_exact=True)


def test_chunk_tables_must_hold_their_own_variant_ids(complete4, tmp_path):
    """Verified from the ids in the table, not from counts: a chunk with the right number of
    rows and a matching checksum, but another chunk's variants, is refused."""
    d = _copy(complete4, tmp_path / "study")
    f = d / "chunks" / "r000_c00002.parquet"
    df = pd.read_parquet(f)
    df["variant"] += 4  # variants 12-15 in the file of 8-11
    data = SW.parquet_bytes(df)
    f.write_bytes(data)
    m = json.loads((d / SW.MANIFEST).read_text())
    m["chunks"][f.name]["sha256"] = SW.sha256(data)
    (d / SW.MANIFEST).write_text(json.dumps(m))
    with pytest.raises(StudyError, match=re.escape(
            f"{f} is damaged: it should hold variants 8-11 of reading 'paper_calibrated', "
            "it holds 12-15")):
        R.load(d)


def test_variant_coverage_counts_ids_not_rows():
    layout = Layout(("a", "b"), 6, 3)
    df = pd.DataFrame({"reading": ["a"] * 6 + ["b"] * 6,
                       "variant": [0, 1, 2, 3, 4, 5, 0, 1, 1, 3, 4, 4]})
    dup, missing = R._variant_coverage(df, layout)
    assert list(dup) == ["b"] and np.array_equal(dup["b"], [1, 4])
    assert list(missing) == ["b"] and np.array_equal(missing["b"], [2, 5])
    with pytest.raises(StudyError, match="readings \\['c'\\]"):
        R._variant_coverage(pd.DataFrame({"reading": ["c"], "variant": [0]}), layout)


# ------------------------------------------------------------------------------------------
# 2. `complete` only after every chunk is verified


def test_interrupted_resume_of_a_complete_study_is_not_complete(study, reference, complete4,
                                                                xla_cache, tmp_path, capsys):
    d = _copy(complete4, tmp_path / "study")
    SW.atomic_write_bytes(d / R.RESULTS, SW.parquet_bytes(collect(d)))  # as swarm-sweep does
    for k in (2, 5):
        (d / "chunks" / SW.chunk_name(0, k)).unlink()
    killed = _cli(xla_cache, d, "execution.chunk_size=4",
                  env={"SWARM_JAX_FAULT": "after_manifest:1"})
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    manifest = json.loads((d / SW.MANIFEST).read_text())
    assert manifest["complete"] is False
    assert not (d / R.RESULTS).exists()  # the outputs of the complete state are gone
    with pytest.raises(StudyError, match=r"1 of 7 chunks missing: r000_c00005.parquet "
                                         r"\(reading 'paper_calibrated': variants 20-23\)"):
        R.load(d)
    assert report_cli.main([str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "r000_c00005.parquet" in err

    with pytest.warns(PartialStudyWarning, match="variants 20-23"):
        part = R.load(d, allow_partial=True)
    assert "r000_c00005.parquet" in part.attrs["partial"]
    want = _rows(reference, [*range(20), *range(24, 28)])
    pd.testing.assert_frame_equal(part, want, check_exact=True)
    assert report_cli.main(["--allow-partial", str(d)]) == 0
    out = capsys.readouterr()
    assert "warning: partial table (24 rows)" in out.err and "| paper_calibrated |" in out.out

    logs = []
    _run(study, d, 4, log=logs.append)
    assert any("stale lock" in line for line in logs)  # the killed run's lock file
    assert any("6 already done" in line for line in logs)
    assert json.loads((d / SW.MANIFEST).read_text())["complete"] is True
    pd.testing.assert_frame_equal(R.load(d), reference, check_exact=True)


# ------------------------------------------------------------------------------------------
# 3. one writer at a time; a refused run writes nothing


def test_one_writer_at_a_time_and_a_refused_run_writes_nothing(reference, xla_cache, tmp_path):
    d = tmp_path / "study"
    # two writers at once: one may be refused, never both computing into one directory
    procs = [subprocess.Popen(_cli_args(xla_cache, d, "execution.chunk_size=4"),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stderr.close()
    assert sorted(rc for rc, _ in outs) in ([0, 0], [0, 2]), outs
    assert all("is being written by another process" in err for rc, err in outs if rc == 2)
    pd.testing.assert_frame_equal(R.load(d), reference, check_exact=True)
    # the study's own record of its runs, written once accepted
    assert (d / ".hydra" / "config.yaml").exists()
    assert "execution.chunk_size=4" in (d / ".hydra" / "overrides.yaml").read_text()
    runs = json.loads((d / SW.MANIFEST).read_text())["runs"]
    assert runs[-1]["overrides"][-1] == "execution.chunk_size=4"
    before = _snapshot(d)

    with study_lock(d, log=lambda _: None):  # this process is the writer now
        second = _cli(xla_cache, d, "execution.chunk_size=4")
        assert json.loads((d / LOCK).read_text())["pid"] == os.getpid()
    assert second.returncode == 2
    assert f"is being written by another process (pid {os.getpid()}" in second.stderr
    assert "study ci_smoke" not in second.stdout + second.stderr  # refused before the study
    assert _snapshot(d) == before and not (d / LOCK).exists()

    other = _cli(xla_cache, d, "execution.chunk_size=8")
    assert other.returncode == 2 and "chunk_size/shard (4" in other.stderr
    assert _snapshot(d) == before  # .hydra/, the log, the manifest: all untouched


def test_a_stale_lock_is_taken_over(study, reference, tmp_path):
    d = tmp_path / "study"
    d.mkdir()
    (d / LOCK).write_text(json.dumps({"pid": 2**22 + 1, "host": "gone", "since": "then"}))
    logs = []
    _run(study, d, N, log=logs.append)
    assert any("taking over a stale lock (pid 4194305 on gone" in line for line in logs)
    assert not (d / LOCK).exists()
    pd.testing.assert_frame_equal(collect(d), reference, check_exact=True)


def test_the_lock_is_reentrant_in_a_process_only(tmp_path):
    d = tmp_path / "study"
    with study_lock(d, log=lambda _: None), study_lock(d, log=lambda _: None):
        held = (d / LOCK).read_text()
        probe = subprocess.run(  # another process: the flock is real
            [sys.executable, "-c", "import fcntl, os, sys\n"
             "fcntl.flock(os.open(sys.argv[1], os.O_RDWR), fcntl.LOCK_EX | fcntl.LOCK_NB)",
             str(d / LOCK)], capture_output=True, text=True)
        assert probe.returncode == 1 and "BlockingIOError" in probe.stderr
    assert json.loads(held)["pid"] == os.getpid()
    assert not (d / LOCK).exists()


# ------------------------------------------------------------------------------------------
# 4. damaged files: one line naming the file, status 2, StudyError


def _damage(d: Path, kind: str) -> Path:
    """Damage the study directory ``d``; returns the damaged file."""
    manifest = d / SW.MANIFEST
    chunk = d / "chunks" / SW.chunk_name(0, 3)
    if kind == "manifest_garbage":
        manifest.write_bytes(b"\x00\xff not json {")
        return manifest
    if kind == "manifest_empty":
        manifest.write_bytes(b"")
        return manifest
    if kind == "manifest_truncated":
        manifest.write_bytes(manifest.read_bytes()[:200])
        return manifest
    if kind == "manifest_not_a_manifest":
        manifest.write_text('{"study": "ci_smoke"}')
        return manifest
    if kind == "chunk_checksum":
        data = bytearray(chunk.read_bytes())
        data[len(data) // 2] ^= 0xFF
        chunk.write_bytes(bytes(data))
        return chunk
    if kind == "chunk_garbage_parquet":  # with its checksum recorded: the reader must say so
        chunk.write_bytes(b"PAR1 this is no table PAR1")
        m = json.loads(manifest.read_text())
        m["chunks"][chunk.name]["sha256"] = SW.sha256(chunk.read_bytes())
        manifest.write_text(json.dumps(m))
        return chunk
    raise AssertionError(kind)


DAMAGE = ["manifest_garbage", "manifest_empty", "manifest_truncated", "manifest_not_a_manifest",
          "chunk_checksum", "chunk_garbage_parquet"]


@pytest.mark.parametrize("kind", DAMAGE)
def test_damaged_study_is_named_in_every_reader_and_writer(kind, complete4, xla_cache, tmp_path,
                                                           capsys):
    d = _copy(complete4, tmp_path / "multi" / "shard0")
    bad = _damage(d, kind)
    with pytest.raises(StudyError, match=f"^{re.escape(str(bad))} "):
        R.load(d)
    with pytest.raises(StudyError, match=f"^{re.escape(str(bad))} "):
        R.load(d, allow_partial=True)  # damage is not incompleteness
    assert report_cli.main([str(d)]) == 2
    assert merge_cli.main([str(d.parent)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all(line.startswith(f"error: {bad} ") for line in err), err
    before = _snapshot(d)
    cfg = _cfg(*TINY, "execution.chunk_size=4", "execution.progress=false",
               "execution.cpu_devices=0", f"execution.compilation_cache={xla_cache}")
    with pytest.raises(StudyError, match=f"^{re.escape(str(bad))} "):
        sweep_cli.run(cfg, d)  # swarm-sweep refuses it, and writes nothing there
    assert _snapshot(d) == before


def test_damage_and_missing_paths_from_the_command_lines(reference, complete4, xla_cache, tmp_path,
                                                         capsys):
    d = _copy(complete4, tmp_path / "study")
    _damage(d, "manifest_garbage")
    r = _cli(xla_cache, d, "execution.chunk_size=4")
    assert r.returncode == 2
    assert r.stderr == f"error: {d / SW.MANIFEST} is damaged: not UTF-8 text (byte 0xff at 1)\n"
    assert report_cli.main([str(tmp_path / "missing")]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'missing'} does not exist\n"
    garbage = tmp_path / "results.parquet"
    garbage.write_bytes(b"not parquet at all")
    with pytest.raises(StudyError, match=f"^{re.escape(str(garbage))} is damaged: not a "
                                         "readable Parquet"):
        R.load(garbage)
    assert report_cli.main([str(garbage)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {garbage} is damaged")


# ------------------------------------------------------------------------------------------
# 5. the property: kill anywhere, any chunking, any shard layout


def _kill_plan(rng: random.Random, n_mine: int) -> tuple[dict, str, float]:
    """``(environment, how, delay)``: a fault hook, or a SIGKILL from here at a random moment:
    ``delay`` s after the start (``kill_started``: start-up, lock, acceptance, compile) or
    after its first chunk file appears (``kill_computing``: between and inside chunk writes)."""
    hooks = ["after_chunk_file", "after_manifest"] if n_mine else []
    how = rng.choice([*hooks, "kill_computing", "kill_computing", "kill_started"])
    if how.startswith("after"):
        return {"SWARM_JAX_FAULT": f"{how}:{rng.randint(1, n_mine)}"}, how, 0.0
    return {}, how, rng.uniform(0, 0.5) if how == "kill_computing" else rng.uniform(0, 6)


def _run_and_kill(jobs: list[tuple[list, dict, str, float, Path]]) -> list[int]:
    """Start every job at once; kill the ``kill_*`` ones at their moment; their statuses."""
    procs, t0 = [], time.monotonic()
    for cmd, env, how, delay, d in jobs:
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             env={**os.environ, **env})
        procs.append([p, how, delay, d, None])
    while any(p.poll() is None for p, *_ in procs):
        assert time.monotonic() - t0 < 300
        for job in procs:
            p, how, delay, d, seen = job
            if p.poll() is not None or not how.startswith("kill"):
                continue
            if how == "kill_started":
                seen = t0
            elif seen is None and any((d / "chunks").glob("*.parquet")):
                job[4] = seen = time.monotonic()
            if seen is not None and time.monotonic() - seen >= delay:
                p.kill()
        time.sleep(0.002)
    return [p.wait() for p, *_ in procs]


def _refused_or_equal(path: Path, expected: pd.DataFrame) -> bool:
    """The property at one moment: ``load`` refuses, or gives ``expected`` bit for bit."""
    try:
        df = R.load(path)
    except StudyError:
        return False
    pd.testing.assert_frame_equal(df, expected, check_exact=True)
    return True


#: trials of the property test (each: 1, 2 or 3 shards in turn); raise it for a longer soak
TRIALS = int(os.environ.get("SWARM_JAX_PROPERTY_TRIALS", "3"))


@pytest.mark.parametrize("seed", range(TRIALS))
def test_any_interruption_ends_in_a_refusal_or_the_uninterrupted_table(
        seed, study, reference, xla_cache, tmp_path):
    """Every shard is started at once and killed (a fault hook, or SIGKILL from here at a
    random moment); at each stage every shard and the merge refuse or equal the clean run."""
    rng = random.Random(seed)
    count, chunk = 1 + seed % 3, rng.choice([3, 4, 5, 7, 9, 16])
    root = tmp_path / "multi"
    # the layout the engine makes of the chunk size asked for (balanced chunks)
    layouts = [Layout(("default",), N, balanced_rows(chunk, N), i, count) for i in range(count)]
    dirs = [root / f"shard{i}of{count}" for i in range(count)]
    plans = [_kill_plan(rng, len(lay.chunks())) for lay in layouts]
    if not any(how.startswith("kill") for _, how, _ in plans):  # a real SIGKILL in each trial
        plans[0] = ({}, "kill_computing", rng.uniform(0, 0.5))
    jobs = []
    for i, (d, (env, how, delay)) in enumerate(zip(dirs, plans, strict=True)):
        cmd = _cli_args(xla_cache, d, f"execution.chunk_size={chunk}", f"shard.index={i}",
                        f"shard.count={count}")
        jobs.append((cmd, env, how, delay, d))
    codes = _run_and_kill(jobs)
    assert all(c in (0, -signal.SIGKILL) for c in codes), codes

    # after the kills: every shard, and the whole, either refuse or are exact
    for lay, d in zip(layouts, dirs, strict=True):
        if d.exists() and lay.chunks():
            _refused_or_equal(d, _rows(reference, _shard_variants(lay)))
    _refused_or_equal(root, reference)

    # resume each shard in this process, sometimes first with another chunk size
    final_chunks = set()
    for i, d in enumerate(dirs):
        c = chunk
        if rng.random() < 0.3:
            other = rng.choice([x for x in (3, 4, 5, 7, 9, 16) if x != chunk])
            if (d / SW.MANIFEST).exists():
                before = _snapshot(d)
                with pytest.raises(StudyError, match="chunk_size/shard"):
                    _run(study, d, other, i, count)
                assert _snapshot(d) == before
            else:
                c = other  # nothing there yet: a fresh study with another chunk size
        # a killed writer that had taken the lock left its file, with its name in it
        stale = (d / LOCK).exists() and (d / LOCK).stat().st_size > 0
        logs = []
        _run(study, d, c, i, count, log=logs.append)
        assert stale == any("stale lock" in line for line in logs), logs
        final_chunks.add(c)
        again = Layout(("default",), N, balanced_rows(c, N), i, count)
        if again.chunks():
            assert _refused_or_equal(d, _rows(reference, _shard_variants(again)))

    if len(final_chunks) > 1:  # the shards were run with different chunk sizes
        with pytest.raises(StudyError, match="different layouts"):
            R.load(root)
    else:
        assert _refused_or_equal(root, reference)
