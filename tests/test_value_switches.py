"""Value switches (the k_d formula and its sign, the obstacle damping's sign) as data: the
readings that differ in them alone share one compiled program in a study, with each reading's
own bits."""

import dataclasses
from functools import partial

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import config as C
from swarm_jax import sweep as SW
from swarm_jax.controller import PAPER, Controller, paper_law
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import (
    PAPER_LITERAL,
    VALUE_SWITCHES,
    ModelOptions,
    as_arrays,
)
from swarm_jax.rollout import jit
from swarm_jax.sweep import Execution, collect, run_study
from swarm_jax.sweep.program import _neighbour_sim, program_reading
from swarm_jax.sweep.study import Reading

C.register_sweep_configs()


_cfg = partial(C.compose, "swarm_sweep")


def test_program_keeps_the_computation_switches_and_values_the_numbers():
    m = dataclasses.replace(PAPER_LITERAL, link_kd_sign="potential", obstacle_damping_sign=-1)
    assert m.program() == dataclasses.replace(PAPER_LITERAL, link_kd="zero_at_r0")
    v = m.values()
    assert (v.link_kd, v.link_kd_sign, v.obstacle_damping_sign) == (0.0, -1.0, -1.0)
    assert ModelOptions().values().link_kd == 2.0  # zero_at_r0, the last formula
    # with the rotational field off its two switches decide nothing: one program
    off = dataclasses.replace(PAPER_LITERAL, rotation=False)
    off_ss = dataclasses.replace(off, rotation_gain_force="sum_sensed",
                                 rotation_gain_norm="sum_of_norms")
    assert off.program() == off_ss.program()
    # every other switch names another program
    for name, value in (("obstacle_sum", "mean"), ("obstacle_sum", "own"),
                        ("obstacle_sum", "neighbourhood"), ("rotation", False),
                        ("rotation_gain_force", "sum_sensed"),
                        ("rotation_gain_norm", "sum_of_norms")):
        assert dataclasses.replace(m, **{name: value}).program() != m.program(), (name, value)
    assert set(VALUE_SWITCHES) == {"obstacle_damping_sign", "link_kd", "link_kd_sign"}
    # a law that does not read them as numbers keeps one program per reading
    other = Controller("mine", paper_law)
    assert program_reading(m, other) == (m, None)
    assert program_reading(m, PAPER) == (m.program(), v)


def test_the_interpretation_study_shares_programs_by_computation_switches():
    study = C.study(_cfg("sweep=interpretations"))
    by = {rd.name: program_reading(rd.model)[0] for rd in study.readings}
    same = [("paper_literal", "link_eq25_printed_potential", "link_eq24_zero_at_r1_force",
             "link_eq24_zero_at_r1_potential", "link_zero_at_r0_force",
             "link_zero_at_r0_potential", "r0_sum_per_obstacle_vector_sum"),
            ("literal_no_rotation", "escape_unlimited_no_rotation"),
            ("r0_sum_sum_sensed_sum_of_norms", "escape_unlimited_damping_plus_kov0.5",
             "escape_unlimited_damping_minus_kov0.5")]
    for group in same:
        assert len({by[n] for n in group}) == 1, group
    assert len({by[g[0]] for g in same}) == len(same)
    # 22 readings, 13 programs: 3 obstacle sums x 4 rotation-gain readings, and the rotation
    # off (20 programs while every switch was static)
    assert len(by) == 22 and len(set(by.values())) == 13


@pytest.mark.parametrize("path", ["dense", "cells"])
def test_a_shared_program_gives_each_reading_the_bits_of_its_own_static_program(tmp_path, path):
    """Readings that differ in value switches alone (every k_d formula, both signs of k_d and
    of the damping, k_ov = 0.5 and 0; on the neighbour lists the first two), under the shared
    term's mean, on the smoke study's four U-traps, 2 000 steps (the obstacles are sensed from
    about step 1 500): one program for all, and each reading's rows equal, bit for bit, those
    of the chunk function of that reading alone with its switches static; a replay of them
    compiles one program and reproduces each row (dense path)."""
    cells = ["sim.neighbours=cells"] if path == "cells" else []
    study = C.study(_cfg("sweep=ci_smoke", "sim.n_steps=2000", "sim.metric_every=10",
                         "sweep.space.axes=[{name: gains.c1, values: [0.7]}]", *cells))
    r = lambda **kw: dataclasses.replace(PAPER_LITERAL, obstacle_sum="mean", **kw)  # noqa: E731
    k_ov = (("gains.k_ov", 0.5),)
    readings = (
        Reading("eq25_force_plus", r(link_kd="eq25_printed"), k_ov),
        Reading("eq24_potential_minus", r(link_kd="eq24_zero_at_r1", link_kd_sign="potential",
                                          obstacle_damping_sign=-1), k_ov),
        Reading("r0_potential_minus", r(link_kd="zero_at_r0", link_kd_sign="potential",
                                        obstacle_damping_sign=-1)),
    )[: 2 if cells else 3]
    study = dataclasses.replace(study, readings=readings)
    manifest = run_study(study, tmp_path, Execution(chunk_size=64, progress=False),
                         log=lambda _: None)
    assert manifest["timing"][-1]["programs"] == 1
    assert manifest["timing"][-1]["overflow_reruns"] == 0  # one program, as compared below
    df = collect(tmp_path)

    points, _ = study.space.points(study.base)
    dtype = study.scenarios.batch.robot_x.dtype
    pts = {k: jnp.asarray(v, dtype) for k, v in points.items()}
    n_s = study.scenarios.size
    v = np.arange(len(next(iter(points.values()))) * n_s)
    vp = np.concatenate([v, np.full(64 - len(v), v[-1])])
    finals = []
    for i, rd in enumerate(readings):
        base = as_arrays(study.reading_params[i], dtype)
        sim = _neighbour_sim(study.sim, study.scenarios.batch, base, pts)
        alone = jit(SW.make_chunk_fn(rd.model, sim, tuple(points)))  # the engine's options
        out = alone(base, pts, study.scenarios.batch, jnp.asarray(vp // n_s, jnp.int32),
                    jnp.asarray(vp % n_s, jnp.int32))
        if cells:
            assert sim.neighbours == "cells"
            out, overflow = out
            assert not np.asarray(overflow).any()
        rows = df[df["reading"] == rd.name].sort_values("variant")
        assert len(rows) == len(v)
        for f in METRIC_NAMES:
            assert np.array_equal(rows[f].to_numpy(), np.asarray(getattr(out, f))[: len(v)],
                                  equal_nan=True), (rd.name, f)
        finals.append(tuple(rows["path_length"].to_numpy()))
    # the switches reached the law: every reading's robots took other paths
    assert len(set(finals)) == len(readings)

    if cells:
        return
    # a replay runs the sweep's program too (one for the three readings), with the row's bits
    from swarm_jax.cli import replay as RP

    RP._replay_program.cache_clear()
    some = df[df["variant"] == 0]
    done = RP.replay_variants(tmp_path, manifest, study, some, tmp_path / "replays",
                              figures=False)
    assert sorted(d["reading"] for d in done) == sorted(rd.name for rd in readings)
    assert all(d["differs"] == [] for d in done), [(d["reading"], d["differs"]) for d in done]
    assert RP._replay_program.cache_info().misses == 1
