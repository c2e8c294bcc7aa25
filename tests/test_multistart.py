"""The polish from other starts on an overshoot, and the fewest-moved objective
(mdmp_drake.multistart)."""

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest

from mdmp_drake import cli, hard_scenes, multistart, scenes, verify
from mdmp_drake.loader import load_scene
from mdmp_drake.multistart import Candidate
from mdmp_drake.path import ObstacleOverlap
from mdmp_drake.pipeline import solve
from mdmp_drake.refinement import reweighted
from mdmp_drake.result import FEASIBLE, INFEASIBLE, PolishRecord, RefinementRecord, Result
from mdmp_drake.scene import REFINEMENT_OBJECTIVES, SceneError

OVERSHOOT = Path(__file__).parent / "data" / "scenes" / "overshoot.yaml"


@pytest.fixture(scope="module")
def overshoot_scene():
    return load_scene(OVERSHOOT)


@pytest.fixture(scope="module")
def without_starts(overshoot_scene):
    """The solve with the trigger switched off: the sampling's basin, polished."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(multistart, "OVERSHOOT_RATIO", np.inf)
        return solve(overshoot_scene, joint=False)


@pytest.fixture(scope="module")
def with_starts(overshoot_scene):
    return solve(overshoot_scene)


def test_the_scene_overshoots_without_other_starts(without_starts):
    r = without_starts
    assert r.status == FEASIBLE, r.message
    assert r.sum_d_sampling > multistart.OVERSHOOT_RATIO * r.sum_y
    assert r.sum_d > multistart.OVERSHOOT_RATIO * r.sum_y  # the polish stays in that basin
    assert r.refinement.starts == []


def test_other_starts_fix_the_overshoot(overshoot_scene, with_starts, without_starts):
    r = with_starts
    assert r.status == FEASIBLE, r.message
    assert verify(overshoot_scene, r.trajectory, r.displacements()).feasible
    assert r.sum_y == pytest.approx(without_starts.sum_y)  # the same path
    assert r.sum_d < multistart.OVERSHOOT_RATIO * r.sum_y
    assert r.sum_d < without_starts.sum_d / 3
    kept = [s for s in r.refinement.starts if s.kept]
    assert len(kept) == 1 and kept[0].success and kept[0].sum_d == pytest.approx(
        r.sum_d_polish)
    assert "polish from" in r.message
    assert {o.name for o in r.obstacles if o.d > 0} == {"lower", "upper"}


def test_fewest_moved_trades_displacement_for_moved(overshoot_scene, with_starts):
    r = solve(overshoot_scene, objective="moved", joint=False)
    assert r.status == FEASIBLE, r.message
    assert verify(overshoot_scene, r.trajectory, r.displacements()).feasible
    assert r.moved < with_starts.moved
    assert r.sum_d > with_starts.sum_d  # the trade-off
    assert [s for s in r.refinement.starts if s.kept]


def test_the_starts_survive_the_json_round_trip(with_starts):
    back = Result.from_dict(with_starts.to_dict())
    assert back.refinement.starts == with_starts.refinement.starts
    assert all(isinstance(s, PolishRecord) for s in back.refinement.starts)


def test_refinement_record_reads_starts_from_json_form():
    rec = RefinementRecord(starts=[{"success": True, "message": "zero: 1 moved"}])
    assert rec.starts == [PolishRecord(True, "zero: 1 moved")]
    with pytest.raises(ValueError, match=r"refinement.starts\[0\]"):
        RefinementRecord(starts=[{"bogus": 1}])


def _c(label, sum_d, moved, verified=True):
    return Candidate(label, {}, sum_d, moved, verified)


def test_best_takes_the_verified_candidate_ranked_first():
    inc = _c("incumbent", 1.0, 3)
    others = [_c("a", 0.5, 3, verified=False), _c("b", 0.8, 4), _c("c", 1.2, 2)]
    assert multistart.best("displacement", inc, others).label == "b"
    assert multistart.best("moved", inc, others).label == "c"
    assert multistart.best("displacement", inc, [_c("tie", 1.0, 1)]).label == "incumbent"
    within = 1.0 - multistart.MIN_GAIN / 2  # lower, but within the stated gain
    assert multistart.best("displacement", inc, [_c("near", within, 3)]).label == "incumbent"
    assert multistart.best("moved", inc, [_c("near", within, 3)]).label == "incumbent"
    assert multistart.best("moved", inc, [others[0]]).label == "incumbent"


def test_overshoot_trigger_is_the_stated_ratio():
    ratio = multistart.OVERSHOOT_RATIO
    assert multistart.overshoots(ratio * 0.5 + 1e-6, 0.5)
    assert not multistart.overshoots(ratio * 0.5, 0.5)


def test_first_order_start_is_y_along_the_push_direction():
    ov = {"box": ObstacleOverlap("box", 0.1, 0.1, [0.6, 0.8], [0, 0, 0], 1.0, []),
          "bar": ObstacleOverlap("bar", 0.3, 0.05, [-1.0], [0, 0, 0], 2.0, []),
          "none": ObstacleOverlap("none", 0.0, 0.0, [], [0, 0, 0], 0.0, [])}
    start = multistart.first_order(ov)
    assert set(start) == {"box", "bar"}
    np.testing.assert_allclose(start["box"], [0.06, 0.08])
    np.testing.assert_allclose(start["bar"], [-0.3])


def test_reweighted_scales_only_the_named_weights(overshoot_scene):
    out = reweighted(overshoot_scene, {"lower": 0.25})
    by = {o.name: o.weight for o in out.obstacles}
    assert by["lower"] == pytest.approx(0.25) and by["upper"] == 1.0
    assert reweighted(overshoot_scene, {}) is overshoot_scene


def test_objective_field_is_validated(make_scene):
    assert make_scene().refinement.objective == "displacement"
    assert make_scene(extra="refinement: {objective: moved}").refinement.objective == "moved"
    with pytest.raises(SceneError, match=r"refinement\.objective"):
        make_scene(extra="refinement: {objective: fewest}")


def test_solve_refuses_an_unknown_objective(overshoot_scene):
    with pytest.raises(ValueError, match="objective must be one of"):
        solve(overshoot_scene, objective="fewest")


def test_cli_objective_choices_are_the_scene_objectives():
    parser = cli.build_parser()
    args = parser.parse_args(["solve", "ias", "--objective", "moved"])
    assert args.objective == "moved"
    action = next(a for a in parser._subparsers._group_actions[0].choices["solve"]._actions
                  if a.dest == "objective")
    assert tuple(action.choices) == REFINEMENT_OBJECTIVES


def test_the_polish_clears_what_the_capped_sampling_left():
    """rotate_bar needs about 1 rad on its path; 30 increments of 0.01 rad beyond the first-order
    0.287 rad stop the sampling short, and the polish from where it stopped turns the bar on."""
    scene = scenes.load("rotate_bar")
    capped = dc.replace(scene, refinement=dc.replace(scene.refinement, max_increments=30))
    r = solve(capped, rounds=1)
    assert not r.refinement.success and "max_increments=30" in r.refinement.message
    assert r.status == FEASIBLE, r.message
    assert verify(capped, r.trajectory, r.displacements()).feasible
    cap = r.sum_y + 30 * capped.refinement.delta
    assert r.sum_d_sampling == pytest.approx(cap)
    assert r.sum_d_polish > cap  # beyond what the capped sampling could reach
    kept = [s for s in r.refinement.starts if s.kept]
    assert len(kept) == 1 and kept[0].message.startswith("sampling's last state")
    assert "cleared it" in r.message


def test_an_obstacle_no_rotation_clears_is_named():
    """The straddled pivot: the path crosses the bar's pivot, so no angle clears it and the
    message says so rather than leaving the sampling cap to blame."""
    r = solve(hard_scenes.pivot_scene(), rounds=1)
    assert r.status == INFEASIBLE
    step = f"every {math.degrees(multistart.ROTATION_STEP):g} degrees"
    assert f"no rotation of pivot clears the path, fixed geometry and walls ({step})" in r.message
    assert r.refinement.starts and not any(s.kept for s in r.refinement.starts)
