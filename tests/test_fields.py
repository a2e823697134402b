"""Every force law against values worked by hand, and the invariants the paper implies."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import fields as F
from swarm_jax.params import PAPER_LITERAL, Gains, ModelOptions

G = Gains()  # Table I


def test_target_attraction_outside_is_constant_magnitude():
    # robot 100 east of the target: outside r_tau = 50 -> -k_tp * unit = (-2.8, 0)
    fx, fy = F.target_attraction(jnp.float32(100.0), jnp.float32(0.0), G)
    assert float(fx) == pytest.approx(-2.8)
    assert float(fy) == pytest.approx(0.0)


def test_target_attraction_inside_is_linear_and_continuous():
    # inside r_tau: -k_tp / r_tau * (p_i - p_t) = -2.8/50 * (30, 40) = (-1.68, -2.24)
    fx, fy = F.target_attraction(jnp.float32(30.0), jnp.float32(40.0), G)
    assert (float(fx), float(fy)) == pytest.approx((-1.68, -2.24))
    # |F| -> k_tp at the boundary from both sides
    inside = F.target_attraction(jnp.float32(49.999), 0.0, G)[0]
    outside = F.target_attraction(jnp.float32(50.001), 0.0, G)[0]
    assert float(inside) == pytest.approx(-2.8, rel=1e-4)
    assert float(outside) == pytest.approx(-2.8, rel=1e-4)


def test_target_damping():
    assert tuple(map(float, F.target_damping(2.0, -1.0, G))) == pytest.approx((-1.8, 0.9))


def test_repulsive_magnitude_by_hand():
    # d = 10: (1/10 - 1/30) * 70 / 100 - 1.4 * (10 - 30) = 0.046667 + 28 = 28.046667
    d = jnp.float32(10.0)
    assert float(F.repulsive_magnitude(d, 1 / d, G)) == pytest.approx(28.0466667, rel=1e-6)
    # zero at and beyond r_beta
    assert float(F.repulsive_magnitude(jnp.float32(30.0), 1 / 30.0, G)) == pytest.approx(0.0)
    assert float(F.repulsive_magnitude(jnp.float32(31.0), 1 / 31.0, G)) == 0.0


def test_repulsive_force_points_away_from_obstacle():
    fx, fy = F.repulsive_force(jnp.float32(0.0), jnp.float32(-10.0), G)  # robot south
    assert float(fx) == pytest.approx(0.0)
    assert float(fy) == pytest.approx(-28.0466667, rel=1e-6)


def test_rotation_direction_clockwise_pins_sign():
    # reading 4: with c_or = 1 a robot due east of an obstacle is pushed south
    assert tuple(map(float, F.rotation_direction(1.0, 0.0, 1.0))) == (0.0, -1.0)
    # ... and north of it, east (clockwise: N -> E -> S -> W)
    assert tuple(map(float, F.rotation_direction(0.0, 1.0, 1.0))) == (1.0, 0.0)
    # counter-clockwise flips it
    assert tuple(map(float, F.rotation_direction(1.0, 0.0, -1.0))) == (0.0, 1.0)


def test_rotational_force_perpendicular_to_repulsion():
    rng = np.random.default_rng(0)
    r, phi = rng.uniform(1, 29, 100), rng.uniform(0, 2 * np.pi, 100)  # inside r_beta
    dx, dy = jnp.asarray(r * np.cos(phi), jnp.float32), jnp.asarray(r * np.sin(phi), jnp.float32)
    ftx, fty = (jnp.asarray(rng.normal(size=100), jnp.float32) for _ in range(2))
    rx, ry = F.repulsive_force(dx, dy, G)
    ox, oy = F.rotational_force(dx, dy, ftx, fty, 1.0, G)
    dot = rx * ox + ry * oy
    scale = jnp.hypot(rx, ry) * jnp.hypot(ox, oy) + 1e-6
    assert float(jnp.max(jnp.abs(dot) / scale)) < 1e-5
    assert float(jnp.min(jnp.hypot(ox, oy))) > 0  # every robot within range gets a push


def test_rotational_gain_c1_c2():
    # dot > 0 -> (1 + c1) * norm, else (1 + c2) * norm
    assert float(F.rotational_gain(1.0, 2.0, G)) == pytest.approx(1.7 * 2.0)
    assert float(F.rotational_gain(-1.0, 2.0, G)) == pytest.approx(2.8 * 2.0)
    assert float(F.rotational_gain(0.0, 2.0, G)) == pytest.approx(2.8 * 2.0)  # alpha = pi/2


@pytest.mark.parametrize(
    "reading, expected",
    [
        # (25) as printed: 1.2 * (10 - 20) * 20^2 / 50 - 50/10 = -96 - 5
        ("eq25_printed", -101.0),
        # (24) solved at r1: 1.2 * (10 - 20) * 10^2 / 50 - 50/10 = -24 - 5
        ("eq24_zero_at_r1", -29.0),
        ("zero_at_r0", -2.5),
    ],
)
def test_link_kd_readings(reading, expected):
    assert float(F.link_kd(G, ModelOptions(link_kd=reading))) == pytest.approx(expected)
    flipped = ModelOptions(link_kd=reading, link_kd_sign="potential")
    assert float(F.link_kd(G, flipped)) == pytest.approx(-expected)


def test_link_force_zero_where_the_reading_says():
    for reading, zero_at in [("eq24_zero_at_r1", G.r1), ("zero_at_r0", G.r0)]:
        kd = F.link_kd(G, ModelOptions(link_kd=reading))
        d = jnp.float32(zero_at)
        assert float(F.link_magnitude(d, 1 / d, kd, G)) == pytest.approx(0.0, abs=1e-5)


def test_link_force_printed_reading_attracts_at_short_range():
    # reading 7: with Table I values, eq. (25) as printed makes the link force attractive
    # on (0.5, r1): linked robots are pulled into each other.
    kd = F.link_kd(G, ModelOptions(link_kd="eq25_printed"))
    for d in (1.0, 5.0, 10.0, 19.0):
        assert float(F.link_magnitude(jnp.float32(d), 1 / d, kd, G)) < 0
    # while the zero-at-r0 reading repels below r0 and attracts above
    kd0 = F.link_kd(G, ModelOptions(link_kd="zero_at_r0"))
    assert float(F.link_magnitude(jnp.float32(10.0), 0.1, kd0, G)) > 0
    assert float(F.link_magnitude(jnp.float32(25.0), 0.04, kd0, G)) < 0


def test_link_force_equal_and_opposite():
    kd = F.link_kd(G, ModelOptions(link_kd="zero_at_r0"))
    fij = F.link_force(jnp.float32(12.0), jnp.float32(-5.0), kd, G)
    fji = F.link_force(jnp.float32(-12.0), jnp.float32(5.0), kd, G)
    assert float(fij[0]) == pytest.approx(-float(fji[0]))
    assert float(fij[1]) == pytest.approx(-float(fji[1]))
    # magnitude: d = 13: (50/13 - 2.5) * 50 / 169 - 1.2 * (13 - 20)
    mag = (50 / 13 - 2.5) * 50 / 169 - 1.2 * (13 - 20)
    assert math.hypot(*map(float, fij)) == pytest.approx(mag, rel=1e-5)


def test_finite_at_singularities_values_and_gradients():
    kd = F.link_kd(G, PAPER_LITERAL)  # the reading this test was written for
    zero = jnp.float32(0.0)
    for fn in (lambda x: F.repulsive_force(x, zero, G),
               lambda x: F.link_force(x, zero, kd, G),
               lambda x: F.target_attraction(x, zero, G),
               lambda x: F.rotational_force(x, zero, 1.0, 0.0, 1.0, G)):
        vals = fn(zero)
        assert all(bool(jnp.isfinite(v)) for v in vals)
        grad = jax.grad(lambda x, fn=fn: sum(fn(x)))(zero)
        assert bool(jnp.isfinite(grad))


def test_unit_matches_numpy():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-100, 100, (2, 1000)).astype(np.float32)
    d, inv, nx, ny = F.unit(jnp.asarray(x), jnp.asarray(y))
    np.testing.assert_allclose(np.asarray(d), np.hypot(x, y), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(nx), x / np.hypot(x, y), rtol=1e-5, atol=1e-7)
