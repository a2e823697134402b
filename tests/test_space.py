"""Parameter spaces: samplers, constraints, and refusals naming the key."""

import numpy as np
import pytest

from swarm_jax.params import Params
from swarm_jax.space import Axis, Space, SpaceError


def test_grid_product_and_infeasible_points_left_out():
    space = Space(axes=(Axis("gains.c1", -0.5, 1.5, num=5), Axis("gains.c2", 0.5, 2.5, num=5)))
    pts, report = space.points(Params())
    assert report["sampled"] == 25
    assert report["feasible"] + report["infeasible"] == 25
    assert np.all(pts["gains.c1"] < pts["gains.c2"])
    # c1 = 1.5 >= every c2 <= 1.5 etc.: exactly the pairs with c1 >= c2 are out
    c1, c2 = np.meshgrid(np.linspace(-0.5, 1.5, 5), np.linspace(0.5, 2.5, 5), indexing="ij")
    assert report["infeasible"] == int((c1 >= c2).sum())
    assert "gains.c1 must be < gains.c2 (eq. 20)" in report["reasons"]


@pytest.mark.parametrize("sampler", ["uniform", "sobol", "lhs"])
def test_random_samplers_respect_bounds_and_log_axes(sampler):
    space = Space(axes=(Axis("gains.k_1j", 5.0, 500.0, log=True), Axis("gains.k_jv", 0.3, 3.0)),
                  sampler=sampler, n=64, seed=1)
    pts, report = space.points(Params())
    assert report["feasible"] == 64
    k1 = pts["gains.k_1j"]
    assert k1.min() >= 5.0 and k1.max() <= 500.0
    # log axis: about half the samples below the geometric midpoint 50
    assert 0.3 < np.mean(k1 < 50.0) < 0.7
    again, _ = space.points(Params())
    np.testing.assert_array_equal(again["gains.k_1j"], k1)


def test_user_constraint_filters():
    space = Space(axes=(Axis("gains.r_alpha", 10.0, 40.0, num=7),),
                  constraints=("gains.r_alpha > gains.r0",))
    pts, report = space.points(Params())
    assert np.all(pts["gains.r_alpha"] > 20.0)
    assert report["reasons"]["constraint 'gains.r_alpha > gains.r0'"] == 3


@pytest.mark.parametrize("kwargs, message", [
    (dict(axes=(Axis("gains.c3", 0, 1, num=2),)), "unknown parameter 'gains.c3'"),
    (dict(axes=(Axis("gains.c1", 1.0, 0.0, num=2),)), "range is inverted"),
    (dict(axes=(Axis("gains.c1", 0.5, 0.5, num=3),)), "range is empty"),
    (dict(axes=(Axis("gains.c1", 0, 1),), sampler="sobol", n=0), "sample count"),
    (dict(axes=(Axis("gains.c1", 0, 1, num=2),), sampler="halton"), "sampler must be one of"),
    (dict(axes=(Axis("gains.k_1j", 0.0, 1, num=2, log=True),)), "log axis needs low > 0"),
    (dict(axes=(Axis("gains.c1", 0, 1, num=2),), constraints=("gains.c1 <",)), "cannot parse"),
    (dict(axes=(Axis("gains.c1", 0, 1, num=2),), constraints=("gainz.c1 < 1",)),
     "does not evaluate"),
])
def test_bad_spaces_are_refused(kwargs, message):
    with pytest.raises(SpaceError, match=message):
        Space(**kwargs)


def test_no_feasible_point_is_refused():
    space = Space(axes=(Axis("gains.c1", 2.0, 3.0, num=3),))  # all >= c2 = 1.8
    with pytest.raises(SpaceError, match="no feasible point"):
        space.points(Params())
