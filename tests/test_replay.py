"""``swarm-replay``: a stored run redrawn without simulating; sweep variants re-run from their
rows with the same bits as the sweep; refusals."""

import json
import re

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from swarm_jax import config as C
from swarm_jax import results as R
from swarm_jax import store
from swarm_jax.cli import replay as RP
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.sweep import Execution, run_study

C.register_sweep_configs()
TINY = ["sweep=ci_smoke", "sim.n_steps=300", "sim.metric_every=10"]  # as tests/test_sweep.py


_compose = C.compose


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    run_study(C.study(_compose("swarm_sweep", *TINY)), out,
              Execution(chunk_size=16, progress=False), log=lambda _: None)
    return out


def test_replayed_variants_equal_their_rows_bit_for_bit(study_dir, tmp_path):
    manifest, df = RP.load_table(study_dir)
    study = RP.rebuild_study(manifest)
    rows = RP.select(df, manifest, [0, 13, 27], None, None)  # first, middle, last variant
    done = RP.replay_variants(study_dir, manifest, study, rows, tmp_path, figures=False)
    got = pd.DataFrame([{f: r["metrics"][f] for f in METRIC_NAMES} for r in done])
    want = rows[list(METRIC_NAMES)].reset_index(drop=True)
    pd.testing.assert_frame_equal(got, want, check_exact=True)  # values and dtypes
    assert all(not r["differs"] for r in done)
    # the stored replay: its trajectory and the variant's point, scenario and reading
    ds = store.read(tmp_path / "variant_13")
    row = rows[rows["variant"] == 13].iloc[0]
    assert ds.attrs["matches_sweep"] == 1 and ds.attrs["study_id"] == manifest["study_id"]
    assert store.params_of(ds)["gains.c2"] == row["gains.c2"]
    assert store.model_of(ds) == study.readings[0].model
    assert ds.sizes["time"] == 300 // 20 and np.isfinite(ds["x"].values).all()
    # its config is a swarm-sim config of the same variant
    cfg = OmegaConf.create(ds.attrs["config"])
    assert cfg.scenario.name == row["scenario.name"]
    assert cfg.scenario.index == row["scenario.index"] and cfg.gains.c1 == row["gains.c1"]


def test_a_replay_with_progress_reports_and_keeps_the_rows_bits(study_dir, tmp_path,
                                                                 monkeypatch):
    """With a bar (swarm-replay on a terminal) the program reports after every block, and the
    replayed metrics are still the rows' bits."""
    from swarm_jax.cli import terminal

    heard = []

    class Bar:  # the bar's interface, recording what the program reports
        def __init__(self, n_steps, dt, desc, runs=1):
            heard.append(("bar", n_steps, desc, runs))

        def __call__(self, steps):
            heard.append(steps)

        def close(self):
            heard.append("closed")

    monkeypatch.setattr(terminal, "SimulatedTime", Bar)
    manifest, df = RP.load_table(study_dir)
    rows = RP.select(df, manifest, [2, 5], None, None)
    done = RP.replay_variants(study_dir, manifest, RP.rebuild_study(manifest), rows, tmp_path,
                              figures=False, progress=True)
    assert all(not r["differs"] for r in done)
    assert heard[0] == ("bar", 300, "reading " + done[0]["reading"], 1)  # the lanes: one run
    assert heard[1:] == [*range(10, 301, 10), "closed"]


def test_the_bar_counts_runs_reported_one_after_another():
    """A bar over variants run one at a time: a count below the last is the next run's."""
    from swarm_jax.cli.terminal import SimulatedTime

    bar = SimulatedTime(100, 0.5, runs=2)
    try:
        seen = []
        for steps in (50, 100, 50, 100):
            bar(steps)
            seen.append(bar.bar.n)
        assert seen == [25.0, 50.0, 75.0, 100.0] and bar.bar.total == 100.0
    finally:
        bar.close()


def test_cli_replays_a_query_and_writes_figures(study_dir, tmp_path, capsys):
    rc = RP.main([str(study_dir), "--where", "escaped == 0 and gains.c2 > 2 and "
                  "`scenario.index` == 2", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0, out
    df = R.load(study_dir)
    want = df[(df["escaped"] == 0) & (df["gains.c2"] > 2) & (df["scenario.index"] == 2)]
    assert len(want) >= 1
    lines = out.splitlines()
    # what runs first; the stage timings; each variant's metrics before its figures are drawn
    assert lines[0].startswith(f"swarm-replay: {len(want)} variant") and (
        "of study ci_smoke" in lines[0] and "300 steps of" in lines[0] and
        "1 program to compile" in lines[0]), lines[0]
    assert any(re.match(r"reading paper_calibrated: done in [\d.]+ s: (compiling|loading|"
                        r"compiling or loading) [\d.]+ s \(\d+ program", x) for x in lines), out
    first = lines.index(f"variant {want['variant'].iloc[0]} (paper_calibrated): metrics equal "
                        "the sweep's row bit for bit")
    drawing = lines.index("drawing the figures ...", first)
    assert lines[first + 1].startswith("metrics (rounded") and re.fullmatch(
        r"  reached +(yes|no)", lines[first + 2]) and drawing > first + 2, out
    for k in want["variant"]:
        assert f"variant {k} (paper_calibrated): metrics equal the sweep's row bit for bit" in out
        for f in ("trajectory.nc", "trajectory.png", "distances.png"):
            assert (tmp_path / f"variant_{k}" / f).stat().st_size > 1000
    summary = json.loads((tmp_path / "replay.json").read_text())
    assert [s["variant"] for s in summary] == list(want["variant"])


@pytest.mark.parametrize("args, message", [
    (["--variant", "28"], "--variant [28]: not in the study, whose variant ids are 0..27"),
    (["--variant", "-1"], "--variant [-1]: not in the study"),
    (["--where", "gains.c2 >"], "--where: 'gains.c2 >' cannot be parsed (invalid syntax)"),
    (["--where", "no_such_metric > 1"], "--where: 'no_such_metric > 1' is refused: unknown "
                                        "name 'no_such_metric'"),
    (["--where", "gains.c2 + 1"], "is not a condition: it gives float64 values"),
    (["--where", "gains.c2 > 100"], "matches no variant of the study"),
    (["--reading", "nope", "--variant", "1"], "not readings of the study"),
    ([], "is a study: choose its variants with --variant K or --where QUERY"),
    (["--variant", "1", "--record-every", "15"], "--record-every must be a positive multiple"),
])
def test_bad_choices_are_refused_in_one_line(study_dir, capsys, args, message):
    assert RP.main([str(study_dir), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not (study_dir / "replay").exists()


# ------------------------------------------------------------------------------------------
# Nothing typed or read from a study directory runs as code: --where is parsed (never
# DataFrame.query), a manifest's constraints are parsed before anything else reads it

def _payloads(marker):
    """Escapes that would leave ``marker`` if run (eval with empty builtins, pandas' ``@``)."""
    from test_expressions import MARKER, SUBCLASSES_WALK

    return {"subclasses": SUBCLASSES_WALK.replace(MARKER, str(marker)),
            "import": f"__import__('os').system('touch {marker}') == 0",
            "at_local": "escaped == @__builtins__",
            "at_call": f"@__import__('os').system('touch {marker}') == 0",
            "lambda": f"(lambda: __import__('os').system('touch {marker}'))() == 0",
            "attribute": "gains.c2.__class__ == 0"}


@pytest.mark.parametrize("name", list(_payloads("M")))
def test_where_payloads_are_refused_and_nothing_runs(study_dir, tmp_path, capsys, name):
    marker = tmp_path / "ran"
    text = _payloads(marker)[name]
    assert RP.main([str(study_dir), "--where", text, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --where: ") and " is refused: " in err, err
    assert err.count("\n") == 1
    assert not marker.exists() and not (tmp_path / "out").exists()


def test_where_keeps_the_documented_syntax(study_dir):
    """Bare and backticked dotted names, strings, and/or/not, &, |, ~, in: the rows pandas
    selects for the same condition."""
    df = R.load(study_dir)
    want = df[((df["escaped"] == 0) & (df["gains.c2"] > 2)) | ~df["success"]
              & df["scenario.name"].isin(["u_trap"])]
    for text in ("escaped == 0 and gains.c2 > 2 or not success and "
                 "`scenario.name` in ['u_trap']",
                 "(escaped == 0) & (`gains.c2` > 2) | ~success & (scenario.name == 'u_trap')"):
        got = df[RP.where_mask(df, text)]
        assert 0 < len(got) < len(df)
        pd.testing.assert_frame_equal(got, want, check_exact=True)  # the same rows


def _tampered_study(study_dir, tmp_path, constraint):
    """A copy of the study whose manifest's recorded definition carries ``constraint``."""
    import shutil

    d = tmp_path / "received"
    shutil.copytree(study_dir, d, ignore=shutil.ignore_patterns("replay"))
    m = json.loads((d / "manifest.json").read_text())
    m["definition"]["sweep"]["space"]["constraints"] = [constraint]
    (d / "manifest.json").write_text(json.dumps(m))
    return d


@pytest.mark.parametrize("name", ["subclasses", "import", "lambda"])
def test_a_payload_in_a_received_manifest_runs_nowhere(study_dir, tmp_path, capsys, name):
    """A study directory someone sent, its manifest's constraint a payload: replaying,
    reporting, merging, loading or analysing it refuses it in one line naming the file, and
    the payload never runs (it once ran during ``swarm-replay STUDY --variant 0``, before the
    study id check)."""
    from swarm_jax import global_sensitivity as GS
    from swarm_jax.cli import merge, report

    marker = tmp_path / "ran"
    d = _tampered_study(study_dir, tmp_path, _payloads(marker)[name])
    damaged = f"error: {d / 'manifest.json'} is damaged: definition.sweep.space.constraints[0]: "
    (tmp_path / "multi").mkdir()
    d.rename(tmp_path / "multi" / "shard0")
    shard = tmp_path / "multi" / "shard0"
    damaged = damaged.replace(str(d), str(shard))
    for main, args in ((RP.main, [str(shard), "--variant", "0"]),
                       (RP.main, [str(shard), "--where", "escaped == 0"]),
                       (report.main, [str(shard)]), (merge.main, [str(tmp_path / "multi")])):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith(damaged) and " is refused: " in err and err.count("\n") == 1, err
    with pytest.raises(ValueError, match="is damaged: definition.sweep.space.constraints"):
        R.load(shard)
    with pytest.raises(GS.DesignError, match=re.escape(f"{shard / 'manifest.json'}: sweep.space."
                                                       "constraints: ") + ".* is refused: "):
        GS.design_space(shard)
    assert not marker.exists()
    assert not (shard / "replay").exists() and not (tmp_path / "multi" / "results.parquet"
                                                    ).exists()


def test_a_manifest_with_an_interpolation_is_refused(study_dir, tmp_path, capsys):
    """A recorded definition is resolved: an OmegaConf interpolation in it (which rebuilding
    the study would resolve: environment variables, resolvers) is refused naming the key."""
    d = _tampered_study(study_dir, tmp_path, "gains.c1 < 1")
    m = json.loads((d / "manifest.json").read_text())
    m["definition"]["sweep"]["name"] = "${oc.env:HOME}"
    (d / "manifest.json").write_text(json.dumps(m))
    assert RP.main([str(d), "--variant", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {d / 'manifest.json'} is damaged: definition.sweep.name "
                          "holds an interpolation ('${oc.env:HOME}')"), err


def test_stored_run_is_redrawn_without_simulating(tmp_path, monkeypatch, capsys):
    from swarm_jax.cli.sim import run

    run_dir = tmp_path / "run"
    # the run of tests/test_cli_sim.py (its rollout program: read back from the test run's
    # compilation cache when that module compiled it first)
    record = run(_compose("sim", "scenario=paper_wall", "sim.n_steps=400", "sim.record_every=20",
                          "gains.c1=0.5", "model=paper_literal"), run_dir)
    ds = store.read(run_dir)
    assert ds.sizes["time"] == 400 // 20 and ds.attrs["source"] == "swarm-sim"
    assert json.loads(ds.attrs["metrics"]) == record["metrics"]  # as metrics.json has them
    assert "scenario:" in ds.attrs["config"] and ds.attrs["reading"] == record["reading"]

    import swarm_jax.rollout

    def no_simulation(*_, **__):
        raise AssertionError("swarm-replay RUN_DIR must not simulate")

    monkeypatch.setattr(swarm_jax.rollout, "make_rollout", no_simulation)
    monkeypatch.setattr(swarm_jax.rollout, "simulate", no_simulation)
    out = tmp_path / "redrawn"
    assert RP.main([str(run_dir), "--out", str(out), "--animate"]) == 0
    text = capsys.readouterr().out
    lines, printed = text.splitlines(), text.split()
    assert lines[0].startswith(f"swarm-replay: redrawing {run_dir / 'trajectory.nc'} "
                               "(paper_wall: ") and "nothing is simulated" in lines[0], lines[0]
    drawing = lines.index("drawing the figures and the animation ...")
    assert lines[1] == "metrics (rounded; trajectory.nc has every digit):" and drawing > 2
    reached = "yes" if record["metrics"]["reached"] else "no"
    assert any(re.fullmatch(rf"  reached +{reached}", x) for x in lines[2:drawing]), text
    for f in ("trajectory.png", "distances.png", "animation.gif"):
        assert (out / f).stat().st_size > 1000 and str(out / f) in printed
    assert RP.main([str(tmp_path / "nothing_here")]) == 2
    assert "does not exist" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------
# The study's table as one xarray Dataset (swarm_jax.results.to_dataset / export); here for
# the study this module already ran


def test_grid_study_as_dataset_and_netcdf(study_dir, tmp_path):
    import xarray as xr

    df = R.load(study_dir)
    ds = R.to_dataset(df)
    assert ds.attrs["layout"] == "grid"
    assert dict(ds.sizes) == {"reading": 1, "gains.c1": 3, "gains.c2": 3, "scenario": 4}
    assert set(METRIC_NAMES) <= set(ds.data_vars)
    assert list(ds["scenario"].values) == ["paper_u_trap[0]", "u_trap[0]", "u_trap[1]",
                                           "u_trap[2]"]
    # every row is its cell, bit for bit; the points the constraint c1 < c2 left out are NaN
    assert int(ds["variant"].notnull().sum()) == len(df) == 28
    for _, row in df.iterrows():
        cell = ds.sel(reading=row["reading"], scenario=f"{row['scenario.name']}"
                      f"[{row['scenario.index']}]", **{"gains.c1": row["gains.c1"],
                                                        "gains.c2": row["gains.c2"]})
        for m in ("time_to_target", "min_pair_distance", "formation_error", "swept_angle"):
            assert np.array_equal(cell[m].values, row[m], equal_nan=True), m
        assert cell["variant"].item() == row["variant"] and cell["reached"] == row["reached"]
    assert np.isnan(ds["min_pair_distance"].sel({"gains.c1": 1.4, "gains.c2": 0.5})).all()
    out = R.export(study_dir, tmp_path / "study.nc")
    with xr.open_dataset(out, engine="scipy") as back:
        back = back.load()
    assert back.attrs["study_id"] == json.loads((study_dir / "manifest.json").read_text())[
        "study_id"] and back.attrs["sampler"] == "grid"
    xr.testing.assert_identical(back.drop_attrs(), ds.drop_attrs())


def test_random_points_become_a_variant_dimension(study_dir):
    df = R.load(study_dir)
    df["gains.c1"] += df["point"] * 1e-3  # as a random sampler draws them: no grid
    ds = R.to_dataset(df)
    assert ds.attrs["layout"] == "variants" and dict(ds.sizes) == {"reading": 1, "variant": 28}
    assert ds["gains.c1"].dims == ("variant",) and ds["scenario.name"].dims == ("variant",)
    assert np.array_equal(ds["gains.c1"].values, df["gains.c1"].to_numpy())
    assert ds["reached"].dtype == bool  # no holes: the table's own dtypes
    for m in METRIC_NAMES:
        assert np.array_equal(ds[m].values[0], df[m].to_numpy(), equal_nan=df[m].dtype.kind
                              == "f"), m
    with pytest.raises(ValueError, match="not distinct on the swept axes"):
        R.to_dataset(pd.concat([df, df.assign(variant=df["variant"] + 28)]), grid=True)
