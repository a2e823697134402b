"""The double integrator of eq. (1) (``swarm_jax.dynamics``): the two integrators on motions
they must reproduce, the norm clamp and the smooth saturations of the actuator limits, and the
limits and the integrators as a rollout sees them."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax.controller import Kinematics
from swarm_jax.dynamics import (
    INTEGRATORS,
    SATURATIONS,
    clip_norm,
    rk4,
    semi_implicit_euler,
    smooth_knee,
    smooth_norm,
)
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions, SimParams, replace_flat
from swarm_jax.rollout import simulate


def _start():
    """Two robots (one swarm, robots-first ``(2,)``), complex positions and velocities."""
    return Kinematics(jnp.array([1.0 + 2.0j, -3.0 + 0.5j], jnp.complex64),
                      jnp.array([0.5 - 1.0j, 0.0 + 0.25j], jnp.complex64))


def test_semi_implicit_euler_takes_the_velocity_first_then_the_position():
    k, dt, u = _start(), 0.1, jnp.array([2.0 + 0.0j, -1.0 + 3.0j], jnp.complex64)
    sim = SimParams(dt=jnp.float32(dt), v_max=jnp.float32(jnp.inf), u_max=jnp.float32(jnp.inf))
    out = semi_implicit_euler(lambda kk, t: u, k, 0.0, sim)
    v = np.asarray(k.v) + np.asarray(u) * dt
    np.testing.assert_allclose(np.asarray(out.v), v, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(out.p), np.asarray(k.p) + v * dt, rtol=1e-6)


def test_rk4_is_exact_for_an_acceleration_linear_in_time():
    # u = a + b t: v and p are polynomials of degree 2 and 3, which RK4 integrates exactly
    k, dt = _start(), 0.5
    a, b = jnp.array([1.0 + 0.5j, -2.0 + 0.0j]), jnp.array([0.25 - 1.0j, 0.5 + 0.5j])
    sim = SimParams(dt=dt, v_max=jnp.inf, u_max=jnp.inf)
    t0 = 1.5
    out = rk4(lambda kk, t: a + b * t, k, t0, sim)
    p0, v0, a_, b_ = (np.asarray(x, np.complex128) for x in (k.p, k.v, a, b))
    v = v0 + a_ * dt + b_ * (2 * t0 * dt + dt * dt) / 2
    p = p0 + v0 * dt + a_ * dt * dt / 2 + b_ * (3 * t0 * dt * dt + dt ** 3) / 6
    np.testing.assert_allclose(np.asarray(out.v), v, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(out.p), p, rtol=1e-5)


@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
@pytest.mark.parametrize("saturation", sorted(SATURATIONS))
def test_no_speed_beyond_v_max_after_a_step(integrator, saturation):
    k = _start()
    sim = SimParams(dt=jnp.float32(0.1), v_max=jnp.float32(1.0), u_max=jnp.float32(5.0))
    out = INTEGRATORS[integrator](lambda kk, t: jnp.full(2, 40.0 + 30.0j, jnp.complex64), k, 0.0,
                                  sim, SATURATIONS[saturation])
    assert float(jnp.max(jnp.abs(out.v))) <= 1.0 + 1e-6


def test_clip_norm_scales_down_the_long_vectors_only_and_keeps_their_direction():
    z = jnp.array([3.0 + 4.0j, 0.3 + 0.4j, 0j, -6.0 + 8.0j], jnp.complex64)
    c = np.asarray(clip_norm(z, 2.0))
    np.testing.assert_allclose(np.abs(c), [2.0, 0.5, 0.0, 2.0], rtol=1e-6)
    np.testing.assert_allclose(np.angle(c[[0, 3]]), np.angle(np.asarray(z)[[0, 3]]), rtol=1e-6)
    assert np.array_equal(c[1:3], np.asarray(z)[1:3])  # below the limit: the same bits
    assert np.array_equal(np.asarray(clip_norm(z, jnp.inf)), np.asarray(z))  # inf: no limit
    # the double where: a finite derivative at z = 0
    g = jax.grad(lambda x: jnp.abs(clip_norm(jax.lax.complex(x, 0.0), 2.0)) ** 2)(0.0)
    assert np.isfinite(float(g))


def test_smooth_norm_is_the_identity_near_zero_and_tends_to_the_limit():
    z = jnp.array([1e-3 + 2e-3j, 0.3 - 0.4j, 30.0 + 40.0j, 0j], jnp.complex64)
    s = np.asarray(smooth_norm(z, 2.0))
    r = np.abs(np.asarray(z))
    np.testing.assert_allclose(s[0], np.asarray(z)[0], rtol=1e-6)  # first order: the identity
    assert np.all(np.abs(s) < 2.0) and abs(abs(s[2]) - 2.0) < 2e-3  # below, and near, the limit
    np.testing.assert_allclose(np.angle(s[:3]), np.angle(np.asarray(z)[:3]), rtol=1e-6)
    assert np.abs(s)[1] < r[1]  # it does change a value the hard clamp leaves alone
    assert np.array_equal(np.asarray(clip_norm(z[1], 2.0)), np.asarray(z[1]))
    assert np.array_equal(np.asarray(smooth_norm(z, jnp.inf)), np.asarray(z))  # inf: no limit

    def f(xy):  # the map as R^2 -> R^2, differentiated at z = 0 and far beyond the limit
        w = smooth_norm(jax.lax.complex(xy[0], xy[1]), 2.0)
        return jnp.stack([w.real, w.imag])

    np.testing.assert_allclose(jax.jacfwd(f)(jnp.zeros(2)), np.eye(2), atol=1e-7)
    far = np.asarray(jax.jacfwd(f)(jnp.array([300.0, 400.0])))
    assert np.isfinite(far).all() and np.abs(far).max() > 0


def test_the_velocity_knee_is_the_identity_below_it_and_no_drag_above():
    z = jnp.array([1.0 + 1.0j, 1.79 + 0.0j, 1.9 + 0.0j, 300.0 + 400.0j], jnp.complex64)
    s = np.asarray(smooth_knee(z, 2.0))
    assert np.array_equal(s[:2], np.asarray(z)[:2])  # up to 0.9 v_max: untouched
    assert 1.8 < abs(s[2]) < 1.9 and 1.99 < abs(s[3]) <= 2.0  # float32: 2 - 1e-8 rounds to 2
    assert np.array_equal(np.asarray(smooth_knee(z, jnp.inf)), np.asarray(z))
    d = jax.grad(lambda r: jnp.abs(smooth_knee(jax.lax.complex(r, 0.0), 2.0)))
    assert float(d(1.8)) == pytest.approx(1.0) and 0 < float(d(2.5)) < 1  # C1 at the knee

    def cruise(sat, steps=4000):  # speed under a constant |u| = u_max after 200 s
        v = jnp.float32(0.0)
        for _ in range(steps // 100):
            v = jax.lax.fori_loop(0, 100, lambda _, v: jnp.abs(sat(
                jax.lax.complex(v + 0.25 * 0.05, 0.0), 2.0)), v)
        return float(v)

    # a map that shrinks every value, applied on every step, is a drag: (2 L^2 u dt)^(1/3)
    assert cruise(smooth_norm) == pytest.approx((2 * 4 * 0.25 * 0.05) ** (1 / 3), rel=0.05)
    assert 1.85 < cruise(smooth_knee) < 2.0  # the knee: close to v_max


def test_rk4_and_euler_agree_for_small_steps():
    scn = sj.paper_wall()
    sim = SimOptions(n_steps=1000, record_every=1000)
    _, te = simulate(Params(), scn, DEFAULT_MODEL, sim)
    _, tr = simulate(Params(), scn, DEFAULT_MODEL, dataclasses.replace(sim, integrator="rk4"))
    np.testing.assert_allclose(np.asarray(te.px), np.asarray(tr.px), atol=0.5)


def test_velocity_limit_holds():
    p = replace_flat(Params(), **{"sim.v_max": 1.0})
    _, tr = simulate(p, sj.paper_wall(), DEFAULT_MODEL, SimOptions(n_steps=400, record_every=10))
    assert float(jnp.max(jnp.hypot(tr.vx, tr.vy))) <= 1.0 + 1e-5
