"""The batch layouts: ``per_variant`` (one variant at a time, robots on the vector lanes) gives
every variant the same bits in any batch, on both pair paths; ``auto`` chooses it by the
scene's shapes alone; a replay of a study run that way equals its rows bit for bit."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from swarm_jax import config as C
from swarm_jax import rollout as RO
from swarm_jax import scenarios as S
from swarm_jax.cli import replay as RP
from swarm_jax.errors import SwarmJaxError
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions, as_arrays, replace_flat
from swarm_jax.rollout import simulate
from swarm_jax.sweep import Execution, run_study

C.register_sweep_configs()
SIM = SimOptions(n_steps=40, metric_every=10)
V = 5  # the whole batch; its sub-batches are of 1 and 2 variants


def _case(n_robots: int, n_obstacles: int):
    """``V`` clutter scenes of ``n_robots`` among ``n_obstacles``, each variant its own gains."""
    scn = S.make_batch(S.ScenarioSpec(family="clutter", n_robots=n_robots,
                                      n_obstacles=n_obstacles, cluster_size=80.0),
                       seed=3, count=V)
    c1 = np.linspace(-0.4, 0.8, V)
    p = replace_flat(as_arrays(Params()), **{"gains.c1": jnp.asarray(c1, jnp.float32),
                                             "gains.c2": jnp.asarray(c1 + 1.5, jnp.float32)})
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (V,)), p), scn


@pytest.fixture(scope="module")
def mid():
    """16 robots among 24 obstacles: enough for the neighbour lists to hold some pairs and
    leave others out."""
    return _case(16, 24)


@pytest.fixture(scope="module")
def small():
    """4 robots among 12 obstacles, for the dense path: the layouts' properties do not depend
    on the size, and a dense program of 16 robots compiles about 8x longer than one of 4
    (``python -m benchmarks.compile_time --sizes 4:12 16:24 --batching per_variant --steps
    40``: 32 s against 4.2 s on the 2-core CPU)."""
    return _case(4, 12)


def _np(m):
    return {f: np.asarray(getattr(m, f)) for f in METRIC_NAMES}


@pytest.mark.parametrize("neighbours", ["dense", "cells"])
def test_per_variant_bits_do_not_depend_on_the_batch(small, mid, neighbours):
    """Batches of 1 (a loop of one trip, which XLA could simplify away) and 2 (variants at
    other positions, reordered) give each variant the bits of the whole batch, on the dense
    path and the neighbour lists."""
    p, scn = small if neighbours == "dense" else mid
    sim = dataclasses.replace(SIM, neighbours=neighbours)
    whole, _ = simulate(p, scn, DEFAULT_MODEL, sim, batching="per_variant")
    whole = _np(whole)
    assert np.isfinite(whole["final_distance"]).all() and not whole["nonfinite"].any()
    for idx in ([2], [4, 1])[: 2 if neighbours == "dense" else 1]:
        sub = jax.tree_util.tree_map(lambda x, idx=idx: x[np.asarray(idx)], (p, scn))
        part, _ = simulate(*sub, DEFAULT_MODEL, sim, batching="per_variant")
        for f, a in _np(part).items():
            assert np.array_equal(a, whole[f][idx], equal_nan=a.dtype.kind == "f"), (f, idx)


def test_per_variant_equals_the_lane_layout_to_tolerance(small):
    """The same physics in the other layout: equal to float tolerance (not bitwise: other
    vector code), every count exact."""
    p, scn = small
    a, _ = simulate(p, scn, DEFAULT_MODEL, SIM, batching="per_variant")
    b, _ = simulate(p, scn, DEFAULT_MODEL, SIM, batching="minor_axis")
    a, b = _np(a), _np(b)
    for f, x in a.items():
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, b[f], rtol=2e-4, atol=1e-3, err_msg=f)
        else:
            np.testing.assert_array_equal(x, b[f], err_msg=f)


def test_auto_rule_is_by_the_scene_alone(small, monkeypatch):
    # the paper's scenes and the default study's keep the lane layout; large scenes do not
    assert RO.layout(4, 10) == RO.layout(4, 16) == "minor_axis"
    assert RO.layout(256, 941) == RO.layout(1024, 759) == "per_variant"
    n = 64  # the threshold, n (m + n) pairs, is inclusive
    assert RO.layout(n, RO.LAYOUT_PAIRS // n - n) == "per_variant"
    assert RO.layout(n, RO.LAYOUT_PAIRS // n - n - 1) == "minor_axis"
    assert RO.lanes("auto", 4, 10) == RO.LANES and RO.lanes("auto", 256, 941) == 1
    assert RO.lanes("per_variant", 4, 10) == 1 and RO.lanes("minor_axis", 256, 941) == RO.LANES
    # auto on a scene the rule sends to per_variant runs per_variant's program and bits, for
    # a single run and the batch alike
    p, scn = small
    monkeypatch.setattr(RO, "LAYOUT_PAIRS", 4 * (12 + 4))
    want = _np(simulate(p, scn, DEFAULT_MODEL, SIM, batching="per_variant")[0])
    got = _np(simulate(p, scn, DEFAULT_MODEL, SIM)[0])
    one = _np(simulate(*jax.tree_util.tree_map(lambda x: x[2:3], (p, scn)), DEFAULT_MODEL,
                       SIM)[0])
    for f in METRIC_NAMES:
        assert np.array_equal(got[f], want[f], equal_nan=True), f
        assert np.array_equal(one[f], want[f][2:3], equal_nan=True), f


@pytest.mark.parametrize("bad", ["rows", None, 3])
def test_bad_batching_is_refused_before_anything_runs(small, bad):
    p, scn = small
    with pytest.raises(SwarmJaxError, match="^batching must be one of 'auto', 'minor_axis'"):
        simulate(p, scn, DEFAULT_MODEL, SIM, batching=bad)
    with pytest.raises(SwarmJaxError, match="^batching must be one of"):
        RO.make_rollout(DEFAULT_MODEL, SIM, batching=bad)


def test_a_replay_of_a_per_variant_study_equals_its_rows(tmp_path, monkeypatch):
    """A study whose scenes the rule runs one variant at a time (the threshold lowered so that
    the smoke study's small scenes do): its definition records the layout, and replays of a
    few variants equal their rows bit for bit, the rows computed in chunks of 10 over the test
    run's two host devices (each device mapping over its share, ``shard_map``)."""
    cfg = C.compose("swarm_sweep", "sweep=ci_smoke", "sim.n_steps=30", "sim.metric_every=10")
    lanes = C.study(cfg)  # small scenes: the lane layout, recorded nowhere (ids unchanged)
    assert "batching" not in lanes.definition
    monkeypatch.setattr(RO, "LAYOUT_PAIRS", 1)
    study = C.study(cfg)
    assert study.definition["batching"] == "per_variant"
    assert study.study_id != lanes.study_id
    out = tmp_path / "study"
    run_study(study, out, Execution(chunk_size=10, progress=False), log=lambda _: None)
    manifest, df = RP.load_table(out)
    rebuilt = RP.rebuild_study(manifest)  # the id rebuilt from the definition, layout included
    assert rebuilt.study_id == manifest["study_id"] == study.study_id
    rows = RP.select(df, manifest, [0, 13, len(df) - 1], None, None)
    done = RP.replay_variants(out, manifest, rebuilt, rows, tmp_path / "replays", figures=False)
    got = pd.DataFrame([{f: r["metrics"][f] for f in METRIC_NAMES} for r in done])
    want = rows[list(METRIC_NAMES)].reset_index(drop=True)
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    assert all(not r["differs"] for r in done)
