"""The calibration's ranking on hand-built tables: criteria, residuals, ties broken by the
least departure from the text, and the readings the refinement keeps."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from swarm_jax import calibration as K
from swarm_jax.params import PAPER_LITERAL, ModelOptions, flat_params
from swarm_jax.params import Params as P  # noqa: N817

LITERAL_R0 = dataclasses.replace(PAPER_LITERAL, link_kd="zero_at_r0")  # 1 departure
MEAN_R0 = dataclasses.replace(LITERAL_R0, obstacle_sum="mean")  # 2 departures


def _run(reading: str, model: ModelOptions, family: str, **metrics) -> dict:
    row = {"reading": reading, "point": 0, "scenario.family": family,
           **{k: float(v) for k, v in flat_params(P()).items()},
           **{f"model.{k}": v for k, v in dataclasses.asdict(model).items()}}
    base = {m: np.nan for m in K._REPORTED}
    base.update(success=True, swept_angle=-300.0, passed_side=1.0, formation_error=0.4,
                overspeed_time=0.0, time_to_target=270.0, shape_distortion=0.0,
                first_turn_direction=1.0, first_turn_time=120.0, first_leftward_time=120.0,
                motion_direction=180.0, connectivity_after_formed=1.0)
    base.update(metrics)
    return {**row, **base}


def _table(*readings) -> pd.DataFrame:
    """Per reading ``(name, model, u_trap metrics, wall metrics)``: two starts per case."""
    rows = []
    for name, model, u, w in readings:
        rows += [_run(name, model, "paper_u_trap", **u)] * 2
        rows += [_run(name, model, "paper_wall", **w)] * 2
    return pd.DataFrame(rows)


def test_a_paper_match_scores_zero_and_each_miss_counts_one():
    df = _table(("match", LITERAL_R0, {}, {}),
                ("ccw_u_trap", LITERAL_R0, {"swept_angle": 200.0}, {}),
                ("right_turn_late", LITERAL_R0, {}, {"first_turn_direction": -1.0,
                                                     "first_turn_time": 60.0}))
    r = K.rank(df).set_index("reading")
    assert r.loc["match", "failed"] == 0 and r.loc["match", "score"] == 0
    assert r.loc["ccw_u_trap", "u_clockwise"] == 0 and r.loc["ccw_u_trap", "failed"] == 1
    assert r.loc["right_turn_late", "w_left"] == 0
    assert r.loc["right_turn_late", "w_turn_residual"] == pytest.approx(0.5)
    assert r.loc["right_turn_late", "score"] == pytest.approx(1.5)
    assert list(K.rank(df)["reading"]) == ["match", "ccw_u_trap", "right_turn_late"]


def test_the_two_readings_of_left_are_both_computed_and_one_scores():
    """Fig. 8 as the calibrated swarm does it: first turn to the right at 84 s, moving to the
    figure's left from 103 s, at 165 degrees at t = 120 s. A miss under the heading reading,
    a match under the figure's."""
    wall = {"first_turn_direction": -1.0, "first_turn_time": 84.0,
            "first_leftward_time": 103.0, "motion_direction": 165.0}
    df = _table(("fig8", LITERAL_R0, {}, wall))
    turn, figure = K.rank(df, "turn").iloc[0], K.rank(df, "figure").iloc[0]
    for r in (turn, figure):  # both readings in both tables
        assert r["w_left"] == 0 and r["w_leftward"] == 1
        assert r["w_turn_residual"] == pytest.approx(0.3)
        assert r["w_leftward_residual"] == pytest.approx(17 / 120)
    assert turn["failed"] == 1 and turn["score"] == pytest.approx(1.3)
    assert figure["failed"] == 0 and figure["score"] == pytest.approx(17 / 120)
    # 44 degrees off -x is within the cone of 45; 46 is not; the other way round too
    for direction, inside in ((136.0, 1), (-136.0, 1), (134.0, 0), (-90.0, 0), (np.nan, 0)):
        one = _table(("d", LITERAL_R0, {}, {**wall, "motion_direction": direction}))
        assert K.rank(one, "figure").iloc[0]["w_leftward"] == inside, direction
    with pytest.raises(ValueError, match="left must be one of"):
        K.rank(df, "west")


def test_a_broken_formation_misses_the_connectivity_criterion():
    df = _table(("kept", LITERAL_R0, {}, {}),
                ("broken", LITERAL_R0, {}, {"connectivity_after_formed": 0.36}),
                ("never", LITERAL_R0, {"connectivity_after_formed": np.nan}, {}))
    r = K.rank(df).set_index("reading")
    assert r.loc["kept", "w_connected"] == 1 and r.loc["kept", "failed"] == 0
    assert r.loc["broken", "w_connected"] == 0 and r.loc["broken", "failed"] == 1
    assert r.loc["broken", "w_connectivity_after_formed"] == pytest.approx(0.36)
    assert r.loc["never", "u_connected"] == 0  # never formed: not kept
    edge = _table(("edge", LITERAL_R0, {}, {"connectivity_after_formed": K.CONNECTED_KEPT}))
    assert K.rank(edge).iloc[0]["w_connected"] == 1


def test_a_table_without_the_new_metrics_is_refused():
    df = _table(("old", LITERAL_R0, {}, {})).drop(columns=["motion_direction"])
    with pytest.raises(ValueError, match=r"lacks \['motion_direction'\]"):
        K.rank(df)


def test_the_circular_mean_of_directions_either_side_of_180():
    assert abs(K.circular_mean(pd.Series([179.0, -179.0, np.nan]))) == pytest.approx(180.0)
    assert K.circular_mean(pd.Series([10.0, 30.0])) == pytest.approx(20.0)
    assert np.isnan(K.circular_mean(pd.Series([np.nan])))


def test_a_criterion_counts_the_fraction_of_the_starts_that_meet_it():
    rows = [_run("half", LITERAL_R0, "paper_u_trap"),
            _run("half", LITERAL_R0, "paper_u_trap", success=False, time_to_target=np.nan),
            _run("half", LITERAL_R0, "paper_wall")]
    r = K.rank(pd.DataFrame(rows)).iloc[0]
    assert r["u_success"] == 0.5 and r["u_starts"] == 2 and r["w_starts"] == 1
    assert r["u_time_residual"] == 0.5  # NaN time counts 1, averaged with the match's 0


LIT = "sum/per_obstacle/vector_sum/zero_at_r0/force/1"  # reading names of the calibration
MEAN = "mean/per_obstacle/vector_sum/zero_at_r0/force/1"


def _calibration_study():
    from swarm_jax import config as C

    return C.study(C.compose("swarm_calibrate"))


def test_ties_go_to_the_least_departure_and_the_refinement_keeps_it():
    df = _table((MEAN, MEAN_R0, {"time_to_target": 275.0}, {}),
                (LIT, LITERAL_R0, {"time_to_target": 280.0}, {}),
                ("literal", PAPER_LITERAL, {"time_to_target": 400.0}, {}))
    df[["sim.v_max", "sim.u_max", "gains.r_alpha", "gains.k_ov"]] = [2.0, 0.25, 22.0, 0.0]
    ranked = K.rank(df)
    assert list(ranked["reading"]) == [MEAN, LIT, "literal"]
    # 5 s apart is a tie at tolerance 0.05 (13.5 s); the one departing less wins
    assert K.winner(ranked, 0.05)["reading"] == LIT
    assert K.winner(ranked, 0.0)["reading"] == MEAN
    # the refinement keeps the readings that can win, in the winner's order, and centres its
    # grid on the best score
    study = _calibration_study()
    one = K.refine_study(study, ranked, 0.05, max_readings=1)
    assert [r.name for r in one.readings] == [LIT]
    both = K.refine_study(study, ranked, 0.05, max_readings=3)
    assert {r.name for r in both.readings} == {LIT, MEAN}  # "literal" is no contender
    axes = {a.name: a.values for a in both.space.axes}
    assert 2.0 in axes["sim.v_max"] and min(axes["sim.u_max"]) < 0.25  # past the grid's end
    assert both.study_id != study.study_id and K.on_edge(study, ranked.iloc[0]) == [
        "sim.u_max", "gains.r_alpha"]


def test_refined_values_look_between_and_beyond_the_coarse_points():
    assert K.refined_values([1.0, 2.0, 4.0], 2.0, 3) == [1.0, 2.0, 4.0]
    assert K.refined_values([1.0, 2.0, 4.0], 4.0, 3) == [2.0, 4.0, 8.0]  # past the end
    assert K.refined_values([0.25, 0.5, 1.0], 0.25, 3) == [0.125, 0.25, 0.5]
    assert K.refined_values([1.0, 2.0, float("inf")], float("inf")) == [1.0, 2.0, float("inf")]
    with pytest.raises(ValueError, match="not one of the coarse values"):
        K.refined_values([1.0, 2.0], 3.0)
