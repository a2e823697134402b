"""The smooth saturation of the actuator limits (``SimOptions.saturation``; the functions
themselves are tested with the integrators, ``tests/test_dynamics.py``): the refusal of an
unknown value, the hard clamp as the default with the same bits, and
gradients through the limits against central differences on tiny scenes (float64)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax import scenarios as S
from swarm_jax.errors import SwarmJaxError
from swarm_jax.params import limits_name, replace_flat

GAINS = ("gains.c1", "gains.k_tp")


def test_an_unknown_saturation_is_refused_naming_the_key():
    with pytest.raises(SwarmJaxError, match=r"^sim.saturation must be one of \['hard', "
                                            r"'smooth'\], got 'soft'$"):
        sj.SimOptions(saturation="soft")


def test_the_limits_name_records_the_smooth_saturation():
    assert limits_name(2.0, 0.25) == limits_name(2.0, 0.25, "hard") == "paper"
    assert limits_name(2.0, 0.25, "smooth") == "paper+smooth"


@pytest.fixture(scope="module")
def tiny():
    return sj.from_points([(0, 0), (5, 0), (0, 5)], [(20, 2), (20, 8)], (60, 10))


def test_hard_is_the_default_with_the_same_bits_and_smooth_differs(tiny):
    sim = sj.SimOptions(n_steps=100, metric_every=10, record_every=10)
    ref = sj.simulate(sj.Params(), tiny, sim=sim)
    hard = sj.simulate(sj.Params(), tiny, sim=sj.SimOptions(
        n_steps=100, metric_every=10, record_every=10, saturation="hard"))
    smooth = sj.simulate(sj.Params(), tiny, sim=sj.SimOptions(
        n_steps=100, metric_every=10, record_every=10, saturation="smooth"))
    for a, b in zip(jax.tree_util.tree_leaves(ref), jax.tree_util.tree_leaves(hard), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
    # from rest the hard clamp accelerates at |u| = u_max (1.25 after 5 s); the smooth
    # saturation keeps |u| below u_max, so the swarm is slower
    speed = np.hypot(np.asarray(ref[1].vx), np.asarray(ref[1].vy))
    speed_s = np.hypot(np.asarray(smooth[1].vx), np.asarray(smooth[1].vy))
    assert speed.max() == pytest.approx(0.25 * 5.0, rel=1e-3) and speed_s.max() < speed.max()
    assert not np.array_equal(np.asarray(ref[1].px), np.asarray(smooth[1].px))


def _scenes():
    """The paper's U trap (nothing sensed in 200 steps: every robot pulled straight at the
    target, its input clamped) and a tiny scene whose obstacles are sensed from the start,
    padded to one shape and stacked: one compiled program per saturation."""
    f64 = jnp.float64
    u = S.from_points(S.PAPER_ROBOTS_U, S.PAPER_U_OBSTACLES_CORRECTED, S.PAPER_U_TARGET,
                      rotation=1.0, dtype=f64)
    t = S.from_points([(0, 0), (5, 0), (0, 5)], [(20, 2), (20, 8)], (60, 10), dtype=f64)
    return S.stack([u, S.pad(t, 4, 10)])


def _gradients(saturation):
    """``(jacobian (2 scenes, 2 gains), central differences (2, 2))`` of the final distance
    after 200 steps at the default params, float64."""
    sim = sj.SimOptions(n_steps=200, metric_every=10, saturation=saturation)
    scn = _scenes()
    base = sj.Params()

    def final_distance(x):
        p = replace_flat(base, **dict(zip(GAINS, x, strict=True)))
        d = sj.simulate(p, scn, sim=sim)[0].final_distance
        return d, d

    jac = jax.jit(jax.jacfwd(final_distance, has_aux=True))
    x0 = jnp.array([base.gains.c1, base.gains.k_tp], jnp.float64)
    g, _ = jac(x0)
    h = 1e-5
    fd = np.stack([(np.asarray(jac(x0 + e)[1]) - np.asarray(jac(x0 - e)[1])) / (2 * h)
                   for e in h * jnp.eye(2, dtype=jnp.float64)], axis=1)
    return np.asarray(g), fd


def test_smooth_saturation_keeps_the_gradients_the_hard_clamp_loses():
    with jax.enable_x64(True):
        hard, hard_fd = _gradients("hard")
        smooth, smooth_fd = _gradients("smooth")
    # rows: paper U trap, tiny scene; columns: c1, k_tp (docs/sensitivity.md has the numbers)
    # the U trap, nothing sensed yet: c1 plays no part under either saturation
    assert hard[0, 0] == 0.0 and smooth[0, 0] == 0.0 and smooth_fd[0, 0] == 0.0
    # ... and the attraction gain none through the hard clamp (its input is always |u| = u_max
    # straight at the target), a clear one through the smooth saturation
    assert abs(hard[0, 1]) < 1e-12 and abs(hard_fd[0, 1]) < 1e-8
    assert abs(smooth[0, 1]) > 1e-3
    # every derivative agrees with the central difference of its own rollout
    np.testing.assert_allclose(smooth, smooth_fd, rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(hard[1], hard_fd[1], rtol=1e-4)
    assert np.all(np.abs(smooth[1]) > 1e-3)  # the tiny scene: c1 and k_tp both matter


def test_the_config_key_reaches_the_study_its_id_and_its_limits_name():
    from swarm_jax import config as C

    def study(*over):
        return C.study(C.compose("swarm_sweep", "sweep=ci_smoke", *over))

    default, hard, smooth = study(), study("sim.saturation=hard"), study("sim.saturation=smooth")
    # the hard clamp stays out of the definition: the ids of the studies run before the option
    assert "saturation" not in default.definition["sim"]
    assert hard.study_id == default.study_id and hard.sim == default.sim
    assert smooth.sim.saturation == "smooth" and smooth.study_id != default.study_id
    assert {smooth.limits(r) for r in smooth.readings} == {
        default.limits(r) + "+smooth" for r in default.readings}
    with pytest.raises(C.ConfigError, match=r"^sim.saturation must be one of"):
        study("sim.saturation=soft")
