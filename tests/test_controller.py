"""The control law of eq. (8) (``swarm_jax.controller``) on tiny hand-made scenes: its three
terms where each acts alone, the readings of the shared obstacle term, the link forces' balance,
padded robots, and the control law as an argument (``Controller``, ``apply``)."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import fields as F
from swarm_jax import scenarios as S
from swarm_jax.controller import (
    PAPER,
    Controller,
    Kinematics,
    apply,
    control_input,
    link_term,
    obstacle_term,
    paper_law,
    target_term,
)
from swarm_jax.params import DEFAULT_MODEL, Gains, Params
from swarm_jax.swarm import world

G = Gains()


def _scene(robots, obstacles, target=(200.0, 0.0), velocities=None):
    """One swarm, robots-first ``(n,)`` (the batch-major layout of one swarm is the same)."""
    scn = S.from_points(robots, obstacles, target)
    p = jnp.asarray(scn.robot_x) + 1j * jnp.asarray(scn.robot_y)
    v = jnp.zeros_like(p) if velocities is None else jnp.asarray(velocities, p.dtype)
    return Kinematics(p, v), world(scn), scn


def test_far_from_obstacles_and_partners_the_input_is_the_target_term_of_eq_9():
    # two robots 100 apart (beyond r_alpha), the obstacle 200 away (beyond r_beta)
    k, w, _ = _scene([(0.0, 0.0), (0.0, 100.0)], [(0.0, -200.0)],
                     velocities=[1.0 + 0.5j, -0.5 + 0.0j])
    u = control_input(k, w, G, DEFAULT_MODEL)
    ax, ay = F.target_attraction(k.px - w.tx, k.py - w.ty, G)
    dx, dy = F.target_damping(k.vx - w.tvx, k.vy - w.tvy, G)
    np.testing.assert_allclose(np.asarray(u), np.asarray((ax + dx) + 1j * (ay + dy)), rtol=1e-6)
    (tx, ty), field = target_term(k, w, G)
    np.testing.assert_array_equal(np.asarray(field[0]), np.asarray(ax))
    assert np.abs(np.asarray(u)).min() > 0


@pytest.fixture(scope="module")
def near_obstacles():
    # robot 0 senses both obstacles, robot 1 one of them, robot 2 none (r_beta: default gains)
    r = G.r_beta
    return _scene([(0.0, 0.0), (0.0, 0.6 * r), (0.0, 5.0 * r)],
                  [(0.3 * r, 0.0), (-0.3 * r, 0.4 * r)])


def test_the_shared_readings_of_eq_11_are_the_sum_and_the_mean_of_the_own_terms(near_obstacles):
    k, w, _ = near_obstacles
    (_, field) = target_term(k, w, G)
    term = {s: np.asarray(obstacle_term(k, w, G, field,
                                        dataclasses.replace(DEFAULT_MODEL, obstacle_sum=s)))
            for s in ("own", "sum", "mean")}
    own = term["own"]
    assert own[0] != 0 and own[1] != 0 and own[2] == 0  # robot 2 senses nothing
    np.testing.assert_allclose(term["sum"], np.full(3, own.sum()), rtol=1e-5)
    np.testing.assert_allclose(term["mean"], np.full(3, own.sum() / 3), rtol=1e-5)


def test_without_the_rotation_one_obstacle_pushes_straight_away():
    # one sensed obstacle above robot 0 (robot 1 far away senses nothing)
    k, w, _ = _scene([(0.0, 0.0), (0.0, -5.0 * G.r_beta)], [(0.0, 0.4 * G.r_beta)])
    (_, field) = target_term(k, w, G)
    opts = dataclasses.replace(DEFAULT_MODEL, obstacle_sum="own")
    without = complex(obstacle_term(k, w, G, field, dataclasses.replace(opts, rotation=False))[0])
    with_rot = complex(obstacle_term(k, w, G, field, opts)[0])
    assert without.real == 0 and without.imag < 0  # along p_i - p_o: -y
    assert with_rot.real != 0  # the rotational field of eqs. (15)-(20) turns it sideways


def test_link_forces_between_two_robots_are_equal_and_opposite():
    # close: pushed apart (robot 0 towards -x); near r_alpha: pulled together; beyond: nothing
    for d, sign in ((0.4 * G.r0, -1), (0.95 * G.r_alpha, 1), (1.05 * G.r_alpha, 0)):
        k, w, _ = _scene([(0.0, 0.0), (d, 0.0)], [(1e4, 1e4)])
        f = np.asarray(link_term(k, w, G, F.link_kd(G, DEFAULT_MODEL)))
        np.testing.assert_allclose(f[0], -f[1], rtol=1e-6, atol=1e-7)
        assert f[0].imag == 0 and np.sign(f[0].real) == sign, (d, f)


def test_a_padded_robot_gets_no_input():
    _, _, scn = _scene([(0.0, 0.0), (10.0, 0.0)], [(5.0, 5.0)])
    padded = S.pad(scn, n_robots=3, n_obstacles=2)
    w = world(padded)
    k = Kinematics(jnp.asarray(padded.robot_x) + 1j * jnp.asarray(padded.robot_y),
                   jnp.zeros(3, jnp.complex64))
    u = np.asarray(control_input(k, w, G, DEFAULT_MODEL))
    assert u[2] == 0 and np.all(u[:2] != 0)


def test_apply_runs_the_paper_law_and_a_law_without_neighbour_lists_gets_no_slots(near_obstacles):
    k, w, _ = near_obstacles
    p = Params()
    assert PAPER.law is paper_law and PAPER.neighbour_lists
    np.testing.assert_array_equal(np.asarray(apply(PAPER, k, w, p, None, DEFAULT_MODEL)),
                                  np.asarray(control_input(k, w, G, DEFAULT_MODEL)))
    seen = {}

    def law(k, w, params, own, opts):  # takes no slots: apply must not pass any
        seen["own"] = own
        return jnp.zeros_like(k.p) + own

    u = apply(Controller("mine", law), k, w, p, 2.0, DEFAULT_MODEL, obstacles=object(),
              robots=object())
    assert seen["own"] == 2.0 and np.array_equal(np.asarray(u), np.full(3, 2.0 + 0j))
