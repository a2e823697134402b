"""Parameter spaces: samplers, constraints, and refusals naming the key."""

import re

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
    (dict(axes=(Axis("gains.c1", 0, 1, num=2),), constraints=("gains.c1 <",)), "cannot be parsed"),
    (dict(axes=(Axis("gains.c1", 0, 1, num=2),), constraints=("gainz.c1 < 1",)),
     "unknown name .gainz.c1."),
])
def test_bad_spaces_are_refused(kwargs, message):
    with pytest.raises(SpaceError, match=message):
        Space(**kwargs)


def test_no_feasible_point_is_refused():
    space = Space(axes=(Axis("gains.c1", 2.0, 3.0, num=3),))  # all >= c2 = 1.8
    with pytest.raises(SpaceError, match="no feasible point"):
        space.points(Params())


# --- the designs of global sensitivity (saltelli, morris): SALib's order, none left out

_GSA_AXES = (Axis("gains.c1", -0.5, 2.0), Axis("gains.c2", 0.6, 3.0, offset_of="gains.c1"),
             Axis("gains.k_1j", 10.0, 250.0, log=True))


def test_saltelli_keeps_salibs_points_in_order_and_the_offset():
    from SALib.sample import sobol

    space = Space(axes=_GSA_AXES, sampler="saltelli", n=16, seed=3)
    pts, report = space.points(Params())
    assert report == {"sampled": 16 * 5, "feasible": 16 * 5, "infeasible": 0, "reasons": {}}
    u = sobol.sample(space.salib_problem(), 16, calc_second_order=False, seed=3)
    assert u.shape == (16 * 5, 3)
    np.testing.assert_array_equal(space.unit_design(), u)
    assert np.array_equal(pts["gains.c1"], -0.5 + 2.5 * u[:, 0])
    delta = 0.6 + 2.4 * u[:, 1]
    assert np.array_equal(pts["gains.c2"], pts["gains.c1"] + delta)  # c2 = c1 + delta
    assert np.all(pts["gains.c1"] < pts["gains.c2"])
    log_k = np.log(10.0) + u[:, 2] * (np.log(250.0) - np.log(10.0))  # uniform in log
    assert np.array_equal(pts["gains.k_1j"], np.exp(log_k))
    assert pts["gains.k_1j"].min() >= 10.0 and pts["gains.k_1j"].max() <= 250.0
    # Saltelli's blocks: row 1 + i of each block is row 0 with column i from the last row (B)
    blocks = u.reshape(16, 5, 3)
    for i in range(3):
        other = [j for j in range(3) if j != i]
        assert np.array_equal(blocks[:, 1 + i, other], blocks[:, 0, other])
        assert np.array_equal(blocks[:, 1 + i, i], blocks[:, 4, i])
    assert space.salib_problem()["names"] == ["gains.c1", "gains.c2 - gains.c1", "gains.k_1j"]


def test_morris_trajectories_are_one_at_a_time_on_the_levels():
    from SALib.sample import morris

    space = Space(axes=_GSA_AXES, sampler="morris", n=6, seed=2, levels=4)
    pts, report = space.points(Params())
    u = space.unit_design()
    assert u.shape == (6 * 4, 3) and report["feasible"] == 24
    np.testing.assert_array_equal(u, morris.sample(space.salib_problem(), 6, num_levels=4,
                                                   seed=2))
    assert set(np.round(u.ravel() * 3, 12)) <= {0.0, 1.0, 2.0, 3.0}  # 4 levels
    steps = np.diff(u.reshape(6, 4, 3), axis=1)
    assert np.all((steps != 0).sum(axis=-1) == 1)  # each step moves exactly one factor
    assert np.all(pts["gains.c1"] < pts["gains.c2"])


def test_a_design_refuses_infeasible_points_instead_of_leaving_them_out():
    box = (Axis("gains.c1", -0.5, 2.0), Axis("gains.c2", 0.1, 3.0))  # c1 >= c2 in a corner
    assert Space(axes=box, sampler="sobol", n=64).points(Params())[1]["infeasible"] > 0
    for sampler, n in (("saltelli", 16), ("morris", 8)):
        with pytest.raises(SpaceError, match=f"sampler={sampler}: .* design points are "
                                             r"infeasible .*offset_of"):
            Space(axes=box, sampler=sampler, n=n).points(Params())


@pytest.mark.parametrize("kwargs, message", [
    (dict(sampler="saltelli", n=12), r"sweep.space.n must be a power of 2 for sampler saltelli"),
    (dict(sampler="morris", n=4, levels=1), r"sweep.space.levels must be an integer >= 2"),
    (dict(sampler="saltelli", n=0), r"sweep.space.n \(sample count\) must be >= 1"),
    (dict(axes=(), sampler="morris", n=4), "sweep.space.axes is empty: sampler morris"),
    (dict(axes=(Axis("gains.c2", 0.1, 1.0, offset_of="gains.c1"),), sampler="saltelli", n=4),
     r"sweep.space.axes\[0\].offset_of: 'gains.c1' is not another axis"),
    (dict(axes=(Axis("gains.c1", 0, 1, offset_of="gains.c1"),), sampler="saltelli", n=4),
     r"sweep.space.axes\[0\].offset_of: 'gains.c1' is not another axis"),
    (dict(axes=(Axis("gains.c1", 0, 1), Axis("gains.c2", 0.1, 1, offset_of="gains.c1"),
                Axis("gains.k_jv", 0.1, 1, offset_of="gains.c2")), sampler="saltelli", n=4),
     r"sweep.space.axes\[2\].offset_of: 'gains.c2' is itself an offset"),
])
def test_bad_designs_are_refused(kwargs, message):
    with pytest.raises(SpaceError, match=message):
        Space(**{"axes": _GSA_AXES, **kwargs})


def test_an_offset_on_a_grid_shears_it():
    space = Space(axes=(Axis("gains.c1", 0.0, 1.0, num=3),
                        Axis("gains.c2", 0.5, 1.0, num=2, offset_of="gains.c1")))
    pts, report = space.points(Params())
    assert report["infeasible"] == 0
    np.testing.assert_array_equal(pts["gains.c2"], [0.5, 1.0, 1.0, 1.5, 1.5, 2.0])


def test_a_constraint_is_parsed_never_run(tmp_path):
    """The escape from eval with empty builtins (it reaches os.system) and other code in a
    constraint: refused naming the construct, before anything is evaluated (no marker file)."""
    from test_expressions import MARKER, SUBCLASSES_WALK

    marker = tmp_path / "ran"
    axes = (Axis("gains.c1", 0, 1, num=2),)
    for text, construct in [(SUBCLASSES_WALK, "a call of [c for c in"),
                            (f"__import__('os').system('touch {MARKER}') == 0",
                             "a call of __import__('os').system"),
                            ("gains.c1.__class__ == 0", "unknown name 'gains.c1.__class__'"),
                            ("gains.r_alpha > 'gains.r0'", "the string 'gains.r0'")]:
        with pytest.raises(SpaceError, match=r"^sweep\.space\.constraints: .* is refused: "
                           + re.escape(construct)):
            Space(axes=axes, constraints=(text.replace(MARKER, str(marker)),))
    assert not marker.exists()


def test_constraints_combine_with_and_or_not_element_wise():
    """and / or / not over the sampled points (with eval they failed on arrays of more than one
    point: the truth value of an array is ambiguous)."""
    space = Space(axes=(Axis("gains.c1", -0.5, 1.5, num=5), Axis("gains.c2", 0.5, 2.5, num=5)),
                  constraints=("gains.c1 > 0 and not gains.c2 > 2 or gains.c1 == -0.5",))
    pts, report = space.points(Params())
    c1, c2 = np.meshgrid(np.linspace(-0.5, 1.5, 5), np.linspace(0.5, 2.5, 5), indexing="ij")
    keep = (((c1 > 0) & ~(c2 > 2)) | (c1 == -0.5)) & (c1 < c2)  # and the rule c1 < c2
    assert 0 < keep.sum() < 25
    assert np.array_equal(pts["gains.c1"], c1[keep]) and np.array_equal(pts["gains.c2"],
                                                                         c2[keep])
    assert report["reasons"]["constraint 'gains.c1 > 0 and not gains.c2 > 2 or gains.c1 == "
                             "-0.5'"] > 0
