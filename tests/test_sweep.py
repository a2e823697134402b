"""The sweep engine and ``swarm-sweep``: resumable, chunking-invariant, one compile, refusals."""

import json
import logging
import os
import re
import subprocess
import sys
from functools import partial
from pathlib import Path

import jax
import pandas as pd
import pytest

from swarm_jax import config as C
from swarm_jax import results as R
from swarm_jax import sweep as SW
from swarm_jax.sweep import Execution, StudyError, collect, run_study

C.register_sweep_configs()
TINY = ["sweep=ci_smoke", "sim.n_steps=300", "sim.metric_every=10"]


_cfg = partial(C.compose, "swarm_sweep")


def _run(out, chunk, *overrides):
    study = C.study(_cfg(*TINY, *overrides))
    manifest = run_study(study, out, Execution(chunk_size=chunk, progress=False),
                         log=lambda _: None)
    return manifest, collect(out)


def _cli(*args, env=None, timeout=300):
    cmd = [sys.executable, "-m", "swarm_jax.cli.sweep", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def _scaled_paper_law(k, w, params, own, model):
    from swarm_jax.controller import control_input

    return own["gain"] * control_input(k, w, params.gains, model)


def test_a_custom_controller_runs_through_the_sweep(tmp_path):
    """A user's law (the paper's times its own gain of 1.0, an exact product) through the
    engine: every metric the bits of the paper's default, under another study id."""
    import dataclasses

    import numpy as np

    from swarm_jax.controller import Controller
    from swarm_jax.metrics import METRIC_NAMES

    study = C.study(_cfg(*TINY))
    mine = dataclasses.replace(study, controller=Controller("scaled", _scaled_paper_law),
                               own={"gain": 1.0})
    assert mine.study_id != study.study_id
    runs = []
    for s, d in ((study, tmp_path / "paper"), (mine, tmp_path / "mine")):
        run_study(s, d, Execution(chunk_size=28, progress=False), log=lambda _: None)
        runs.append(collect(d))
    a, b = runs
    assert len(a) == len(b) == 28  # the 3 x 3 grid less its infeasible points, x 4 scenes
    for col in METRIC_NAMES:
        x, y = a[col].to_numpy(), b[col].to_numpy()
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), col


def test_chunk_size_changes_no_result(tmp_path):
    _, a = _run(tmp_path / "a", 5)
    _, b = _run(tmp_path / "b", 28)
    assert len(a) == 28
    pd.testing.assert_frame_equal(a, b, check_exact=True)  # bit for bit


def test_a_chunk_runs_on_a_device_per_lane_block_it_fills_with_the_same_bits(tmp_path):
    """A chunk of one lane block (64 variants) or fewer runs on one of the test run's two
    devices, a larger one on both: every row has the same bits either way."""
    from swarm_jax.sweep.engine import chunk_devices

    assert len(jax.local_devices()) == 2
    two = ("d0", "d1")
    assert [chunk_devices(two, c, 64) for c in (1, 64, 65, 4096)] == [("d0",), ("d0",), two, two]
    assert chunk_devices(two, 2, 1) == two  # one variant at a time: a device per variant
    assert chunk_devices(("d0",), 4096, 64) == ("d0",)
    grid = ("sweep.space.axes=[{name: gains.c1, low: 0.0, high: 1.4, num: 5}, "
            "{name: gains.c2, low: 0.5, high: 2.5, num: 5}]")
    one, a = _run(tmp_path / "one", 16, grid)
    both, b = _run(tmp_path / "both", 128, grid)
    assert 64 < len(a) <= 128  # the feasible points x 4 scenes: one chunk of two blocks
    assert one["execution"]["devices"] == one["runs"][-1]["devices"] == 1
    assert both["execution"]["devices"] == both["runs"][-1]["devices"] == 2
    pd.testing.assert_frame_equal(a, b, check_exact=True)  # bit for bit


def test_balanced_rows_use_as_many_chunks_as_asked_and_no_more_rows():
    from swarm_jax.sweep.layout import balanced_rows

    assert balanced_rows(2048, 6912) == 1728  # the default study: 4 chunks of 1 728
    assert balanced_rows(8, 28) == 7 and balanced_rows(4, 28) == 4 and balanced_rows(64, 28) == 28
    for req in range(1, 40):
        for n in range(1, 90):
            rows = balanced_rows(req, n)
            assert rows <= req and -(-n // rows) == -(-n // req), (req, n)
            assert rows * (-(-n // rows)) - n < -(-n // req), (req, n)  # padding < a row a chunk


def test_chunks_are_balanced_and_a_directory_of_unbalanced_chunks_resumes(tmp_path,
                                                                         monkeypatch):
    """28 variants asked in chunks of 8 run as 4 chunks of 7; a directory written before
    chunks were balanced (4 chunks of 8, 8, 8, 4; no ``requested_chunk_size``) resumes with its
    own layout, and its table is the balanced run's, bit for bit."""
    manifest, balanced = _run(tmp_path / "balanced", 8)
    assert manifest["execution"]["chunk_size"] == 7
    assert manifest["execution"]["requested_chunk_size"] == 8
    assert sorted(c["rows"] for c in manifest["chunks"].values()) == [7, 7, 7, 7]

    old = tmp_path / "old"
    with monkeypatch.context() as m:
        m.setattr(SW.engine, "balanced_rows", lambda requested, n: requested)
        manifest, _ = _run(old, 8)
    assert sorted(c["rows"] for c in manifest["chunks"].values()) == [4, 8, 8, 8]
    del manifest["execution"]["requested_chunk_size"]
    gone = sorted(manifest["chunks"])[1]
    del manifest["chunks"][gone]
    (old / "chunks" / gone).unlink()
    manifest["complete"] = False
    SW.write_manifest(old, manifest)
    manifest, resumed = _run(old, 8)
    assert manifest["complete"] and manifest["execution"]["chunk_size"] == 8
    assert sorted(c["rows"] for c in manifest["chunks"].values()) == [4, 8, 8, 8]
    pd.testing.assert_frame_equal(resumed, balanced, check_exact=True)


def test_one_compilation_for_all_chunks(tmp_path, caplog):
    SW.program._chunk_program.cache_clear()  # a program kept from an earlier test would not compile
    jax.config.update("jax_log_compiles", True)
    try:
        with caplog.at_level(logging.WARNING):
            manifest, df = _run(tmp_path, 3)
    finally:
        jax.config.update("jax_log_compiles", False)
    chunk_compiles = [r for r in caplog.records if "Compiling jit(chunk)" in r.getMessage()]
    assert len(manifest["chunks"]) == 10  # 28 variants in chunks of 3
    assert len(chunk_compiles) == 1


def test_table_has_every_parameter_label_and_metric(tmp_path):
    _, df = _run(tmp_path, 16)
    from swarm_jax.metrics import METRIC_NAMES
    from swarm_jax.params import PARAM_NAMES

    for col in [*PARAM_NAMES, *METRIC_NAMES, "scenario.family", "scenario.seed",
                "scenario.index", "model.link_kd", "reading", "point", "variant"]:
        assert col in df.columns, col
    assert set(df["scenario.name"]) == {"paper_u_trap", "u_trap"}
    assert (df["gains.c1"] < df["gains.c2"]).all()


def test_other_study_or_chunking_in_same_directory_is_refused(tmp_path):
    _run(tmp_path, 16)
    with pytest.raises(StudyError, match="holds another study"):
        _run(tmp_path, 16, "gains.k_tp=3.0")
    with pytest.raises(StudyError, match="chunk_size"):
        _run(tmp_path, 8)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The TINY study in chunks of 4, run once without interruption (in this process: the
    reference the resumed and the sharded command-line runs must equal bit for bit)."""
    _, table = _run(tmp_path_factory.mktemp("uninterrupted"), 4)
    return table


@pytest.mark.parametrize("fault, kept", [("after_chunk_file:2", 1), ("after_manifest:3", 3)])
def test_resume_after_kill_9_equals_uninterrupted_run(tmp_path, fault, kept, uninterrupted):
    """Killed with SIGKILL between writing a chunk and recording it, or right after recording:
    the rerun keeps exactly the recorded chunks and the final table equals a clean run's."""
    args = [*TINY, "execution.chunk_size=4", "execution.progress=false", "execution.cpu_devices=0"]
    crashed = _cli(*args, f"hydra.run.dir={tmp_path / 'crash'}", env={"SWARM_JAX_FAULT": fault})
    assert crashed.returncode == -9
    manifest = json.loads((tmp_path / "crash" / "manifest.json").read_text())
    assert not manifest["complete"] and not (tmp_path / "crash" / "results.parquet").exists()
    with pytest.raises(StudyError, match="incomplete"):
        R.load(tmp_path / "crash")
    resumed = _cli(*args, f"hydra.run.dir={tmp_path / 'crash'}")
    assert resumed.returncode == 0, resumed.stderr
    assert f"{kept} already done" in resumed.stdout + resumed.stderr
    # the clean run: the same study and chunking, uninterrupted (one for both faults)
    pd.testing.assert_frame_equal(R.load(tmp_path / "crash"), uninterrupted, check_exact=True)


def test_a_program_read_from_the_compilation_cache_is_counted_as_such(tmp_path):
    """The second study of the same shapes reads its chunk program back from the persistent
    cache (the test run's): its timing says so, and the log line says loading, not compile."""
    from swarm_jax.cli.sweep import building

    SW.program._chunk_program.cache_clear()
    first, _ = _run(tmp_path / "a", 7)
    SW.program._chunk_program.cache_clear()  # lowered and compiled again, in this process
    second, _ = _run(tmp_path / "b", 7)
    t = second["timing"][-1]
    assert t["programs"] == 1 and t["programs_from_compilation_cache"] == 1
    assert building(t).startswith("loading ") and "read from the compilation cache" in building(t)
    assert first["timing"][-1]["programs"] == 1
    assert building({"compile_seconds": 2.0, "programs": 2,
                     "programs_from_compilation_cache": 0}) == "compile 2.0 s (2 programs)"
    assert building({"compile_seconds": 2.0, "programs": 2,
                     "programs_from_compilation_cache": 1}) == (
        "compile or load 2.0 s (2 programs, 1 read from the compilation cache)")


def test_a_study_of_another_size_reads_the_program_and_keeps_each_rows_bits(tmp_path):
    """A finer grid (13 points, not 7) on more scenarios (6, not 4) passes tables of the same
    padded shapes (swarm_jax.sweep.program.table_rows): its chunk program is read from the
    cache, not compiled, and the rows both studies hold (3 common points x the 4 common
    scenarios) are the same bits."""
    SW.program._chunk_program.cache_clear()
    first, a = _run(tmp_path / "a", 7)
    SW.program._chunk_program.cache_clear()  # lowered and compiled again, in this process
    second, b = _run(tmp_path / "b", 7, "sweep.space.axes.0.num=4", "sweep.space.axes.1.num=4",
                     "sweep.scenarios.1.count=5")
    assert (first["n_points"], first["n_scenarios"]) == (7, 4)
    assert (second["n_points"], second["n_scenarios"]) == (13, 6)
    t = second["timing"][-1]
    assert t["programs"] == 1 and t["programs_from_compilation_cache"] == 1
    key = ["gains.c1", "gains.c2", "scenario.name", "scenario.index"]
    both = a[key].merge(b[key], on=key)
    assert len(both) == 12
    pick = lambda df: df.merge(both, on=key).sort_values(key).reset_index(drop=True)  # noqa: E731
    common = [c for c in a.columns if c not in ("point", "variant")]
    pd.testing.assert_frame_equal(pick(a)[common], pick(b)[common], check_exact=True)


def test_a_study_at_another_horizon_reads_the_program(tmp_path):
    """The horizon is data of the chunk program (swarm_jax.params.SimOptions.program): the same
    study over 200 steps instead of 300 reads the program from the cache, and its rows are
    those of a shorter run (the replay tests check that they are the bits of a program
    compiled for the horizon)."""
    SW.program._chunk_program.cache_clear()
    first, a = _run(tmp_path / "a", 7)
    SW.program._chunk_program.cache_clear()  # lowered and compiled again, in this process
    second, b = _run(tmp_path / "b", 7, "sim.n_steps=200")
    assert (first["definition"]["sim"]["n_steps"], second["definition"]["sim"]["n_steps"]) == (
        300, 200)
    t = second["timing"][-1]
    assert t["programs"] == 1 and t["programs_from_compilation_cache"] == 1
    assert first["study_id"] != second["study_id"]
    # 100 fewer steps of flight: every swarm has come a shorter way
    assert (b["path_length"].to_numpy() < a["path_length"].to_numpy()).all()


def test_ci_smoke_cli_outputs(tmp_path):
    cache = tmp_path / "xla_cache"
    r = _cli("sweep=ci_smoke", f"hydra.run.dir={tmp_path}", "execution.progress=false",
             f"execution.compilation_cache={cache}")
    assert r.returncode == 0, r.stderr
    assert any(cache.iterdir())  # the compiled chunk function, for the next run
    assert re.search(r"compile [\d.]+ s \(1 program\), run ", r.stdout + r.stderr)
    df = R.load(tmp_path)
    assert len(df) == 28 and df["nonfinite"].sum() == 0
    # long enough to show escapes (the calibrated swarm needs 245-320 s), within the limits
    assert df["success"].mean() > 0.5 and (df["max_speed"] <= 2.0 * (1 + 1e-3)).all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["points"]) == 7 and summary["best"]
    assert (tmp_path / "heatmap.png").stat().st_size > 10_000
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["complete"] and manifest["environment"]["jax"] == jax.__version__
    assert manifest["points"]["infeasible"] == 2
    assert "best points" in r.stdout
    grid = R.load_grid(tmp_path, "escape_rate")  # the paper case and the random U-traps
    assert grid.dims == ("scenario.name", "gains.c1", "gains.c2") and grid.shape == (2, 3, 3)
    pooled = R.load_grid(tmp_path, "escape_rate", pool_scenarios=True)
    assert pooled.dims == ("gains.c1", "gains.c2") and pooled.attrs["scenarios"] == (
        "paper_u_trap[1] + u_trap[3]")


BAD_STUDIES = {
    "unknown parameter": "sweep.space.axes=[{name: gains.c9, low: 0, high: 1, num: 2}]",
    "range is inverted": "sweep.space.axes=[{name: gains.c1, low: 1, high: 0, num: 2}]",
    "sampler must be one of": "sweep.space.sampler=halton",
    "sample count": "sweep.space.sampler=sobol",
    "chunk_size must be >= 1": "execution.chunk_size=0",
    "sweep.scenarios is empty": "sweep.scenarios=[]",
}


@pytest.fixture(scope="module")
def refused_runs(tmp_path_factory):
    """``swarm-sweep`` on each bad study of :data:`BAD_STUDIES` (and into a run directory under
    a file): every command started at once (each is a Python start of 2-3 s), then waited
    for. ``message -> (run directory, returncode, stdout, stderr)``."""
    root = tmp_path_factory.mktemp("refused")
    blocker = root / "file"
    blocker.write_text("not a directory")
    runs = {m: (root / f"run{i}", [override]) for i, (m, override) in
            enumerate(BAD_STUDIES.items())}
    runs["unwritable"] = (blocker / "sub", [])
    procs = {m: subprocess.Popen(
        [sys.executable, "-m", "swarm_jax.cli.sweep", *TINY, *args, f"hydra.run.dir={d}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for m, (d, args) in
        runs.items()}
    done = {}
    for m, p in procs.items():
        out, err = p.communicate(timeout=300)  # read while it runs: a full pipe cannot block it
        done[m] = (runs[m][0], p.returncode, out, err)
    return done


@pytest.mark.parametrize("message", list(BAD_STUDIES), ids=list(BAD_STUDIES.values()))
def test_bad_study_refused_before_compute(refused_runs, message):
    out_dir, rc, _, stderr = refused_runs[message]
    assert rc == 2, stderr
    assert message in stderr
    assert not (out_dir / "manifest.json").exists()


def test_unwritable_output_directory_is_refused(tmp_path, refused_runs):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    # the engine's own check (used by API callers) names the directory and the reason
    with pytest.raises(StudyError, match="is not writable: .*Not a directory"):
        _run(blocker / "sub", 16)
    # from the CLI, Hydra already fails creating its run directory there, before any compute
    _, rc, stdout, stderr = refused_runs["unwritable"]
    assert rc != 0
    assert "Not a directory" in stdout + stderr


def test_submitit_local_shards_and_merge(tmp_path, uninterrupted):
    r = _cli("--multirun", "hydra/launcher=submitit_local", *TINY, "execution.chunk_size=4",
             "execution.progress=false", "execution.cpu_devices=0", "shard.count=2",
             "shard.index=0,1", f"hydra.sweep.dir={tmp_path}",
             "hydra.launcher.timeout_min=10", timeout=600)
    assert r.returncode == 0, r.stderr
    shards = R.shard_dirs(tmp_path)
    assert len(shards) == 2
    merged = subprocess.run([sys.executable, "-m", "swarm_jax.cli.merge", str(tmp_path)],
                            capture_output=True, text=True, timeout=120)
    assert merged.returncode == 0, merged.stderr
    df = R.load(tmp_path)
    assert len(df) == 28 and sorted(df["variant"]) == list(range(28))
    # the same table as one unsharded run of the same chunking
    pd.testing.assert_frame_equal(df, uninterrupted, check_exact=True)


def test_merge_refuses_shards_of_different_studies(tmp_path):
    for i, extra in enumerate([[], ["gains.k_tp=3.0"]]):
        study = C.study(_cfg(*TINY, *extra))
        run_study(study, tmp_path / f"shard_{i}", Execution(chunk_size=16, shard_index=i,
                                                            shard_count=2, progress=False),
                  log=lambda _: None)
    with pytest.raises(StudyError, match="different studies"):
        R.merge_shards(Path(tmp_path))


def test_readings_run_program_by_program_and_released_programs_keep_the_bits(tmp_path,
                                                                            monkeypatch):
    """A study's readings run grouped by program, and past ``PROGRAMS_HELD`` programs the
    engine releases those it is done with (each keeps memory maps until JAX's caches drop
    it: about 100 programs fill a Linux process); the table is the same bits either way."""
    import dataclasses

    from swarm_jax.sweep import engine

    study = C.study(_cfg(*TINY, "sweep.space.axes=[{name: gains.c1, values: [0.7]}]"))
    m = study.readings[0].model
    study = dataclasses.replace(study, readings=(
        SW.Reading("default", m),
        SW.Reading("no_rotation", dataclasses.replace(m, rotation=False)),  # its own program
        SW.Reading("kd_potential", dataclasses.replace(m, link_kd_sign="potential")),
    ))
    released = []
    monkeypatch.setattr(engine, "PROGRAMS_HELD", 1)
    monkeypatch.setattr(engine, "_release_programs",
                        lambda real=engine._release_programs: (released.append(1), real()))
    held = run_study(study, tmp_path / "held_1", Execution(chunk_size=16, progress=False),
                     log=lambda _: None)
    # default and kd_potential (a value switch apart) ran one after the other, then one
    # release before no_rotation's program: two programs built, not three
    assert held["timing"][-1]["programs"] == 2 and released == [1]
    monkeypatch.undo()
    kept = run_study(study, tmp_path / "kept", Execution(chunk_size=16, progress=False),
                     log=lambda _: None)
    assert kept["timing"][-1]["programs"] == 2
    a, b = collect(tmp_path / "held_1"), collect(tmp_path / "kept")
    assert list(a["reading"].unique()) == ["default", "no_rotation", "kd_potential"]
    pd.testing.assert_frame_equal(a, b, check_exact=True)
