"""The closed loop between the phases (mdmp_drake.rounds)."""

import numpy as np
import pytest

from mdmp_drake import hard_scenes, verify
from mdmp_drake.pipeline import solve
from mdmp_drake.result import FEASIBLE, INFEASIBLE, ObstacleResult, Result, RoundRecord
from mdmp_drake.rounds import RAISE, Escalation, conflicts, in_scene
from mdmp_drake.scene import SceneError


@pytest.fixture
def pivot_scene():
    return hard_scenes.pivot_scene()


def test_straddled_pivot_is_infeasible_without_the_closed_loop(pivot_scene):
    r = solve(pivot_scene, rounds=1)
    assert r.status == INFEASIBLE
    assert conflicts(pivot_scene, r) == ["pivot"]
    assert r.rounds == []


def test_straddled_pivot_solves_feasible_through_the_closed_loop(pivot_scene):
    r = solve(pivot_scene)  # planner.rounds defaults to 3
    assert r.status == FEASIBLE, r.message
    assert verify(pivot_scene, r.trajectory, r.displacements()).feasible
    first, kept = r.rounds[0], r.rounds[-1]
    assert first.status == INFEASIBLE and first.conflicts == ["pivot"] and not first.kept
    assert first.changed == []
    assert kept.kept and kept.status == FEASIBLE and kept.round > 1 and kept.changed
    assert kept.sum_d == pytest.approx(r.sum_d) and kept.sum_y == pytest.approx(r.sum_y)
    assert f"closed loop: round {kept.round} of {len(r.rounds)} kept" in r.message
    assert r.scene["hash"] == pivot_scene.content_hash()
    assert [o.mode for o in r.obstacles] == ["rotate"]


def test_escalation_raises_then_fixes(make_scene):
    scene = make_scene(obstacles="  - {name: a, pose: [0, 0, 0], geometry: [!Disc {radius: 0.2}]}"
                                 "\n  - {name: b, pose: [0, 0.5, 0], M: 7, "
                                 "geometry: [!Disc {radius: 0.2}]}")
    esc = Escalation()
    esc.escalate(scene, ["a", "b"])
    assert esc.raised == {"a": RAISE * scene.weights.M_i, "b": RAISE * 7}
    varied = esc.apply(scene)
    assert [o.M for o in varied.obstacles] == [RAISE * scene.weights.M_i, RAISE * 7]
    esc.escalate(scene, ["b"])
    varied = esc.apply(scene)
    assert [o.mode for o in varied.obstacles] == ["translate", "fixed"]
    assert esc.changes(scene) == [f"a: overlap weight M_i {scene.weights.M_i:g} -> "
                                  f"{RAISE * scene.weights.M_i:g}", "b treated as fixed"]
    assert [o.mode for o in scene.obstacles] == ["translate", "translate"], "scene untouched"


def test_a_round_planned_with_a_fixed_obstacle_is_verified_in_the_scene_as_given(make_scene):
    scene = make_scene(obstacles="  - {name: a, pose: [0, 0.8, 0], "
                                 "geometry: [!Disc {radius: 0.1}]}")
    path = np.array([[-1.5, 0, 0], [0, 0, 0], [1.5, 0, 0]], float)
    r = Result(status=INFEASIBLE, trajectory=path.tolist(),
               obstacles=[ObstacleResult(name="a", mode="fixed", pose=[0, 0.8, 0])])
    r = in_scene(scene, r)
    assert r.obstacles[0].mode == "translate" and r.obstacles[0].displacement == [0.0, 0.0]
    assert r.status == FEASIBLE and r.violations == []
    assert r.scene["hash"] == scene.content_hash()


def test_rounds_survive_the_json_round_trip():
    r = Result(rounds=[RoundRecord(1, [], ["p"], 0.5, 3.1, INFEASIBLE, 1.0),
                       RoundRecord(2, ["p treated as fixed"], [], 0.0, 0.0, FEASIBLE, 2.0, True)])
    back = Result.from_dict(r.to_dict())
    assert back.rounds == r.rounds
    with pytest.raises(ValueError, match="rounds"):
        Result.from_dict({"rounds": {}})


@pytest.mark.parametrize("value", [0, 11])
def test_rounds_out_of_range_is_a_scene_error(value, make_scene):
    with pytest.raises(SceneError, match=r"planner\.rounds"):
        make_scene(extra=f"planner: {{rounds: {value}}}")


def test_pivot_square_across_the_path_is_planned_round_as_fixed():
    """A bar square across the path, pivot on it: a raised weight does not keep the planning
    phase off the pivot; treated as fixed, the guide route takes the robot round its end."""
    scene = hard_scenes.pivot_scene(square=True)
    r = solve(scene)
    assert r.status == FEASIBLE, r.message
    assert [k.status for k in r.rounds] == [INFEASIBLE, INFEASIBLE, FEASIBLE]
    assert r.rounds[-1].changed == ["pivot treated as fixed"]
    assert r.obstacles[0].displacement == [0.0]
    assert verify(scene, r.trajectory, r.displacements()).feasible


def test_an_obstacle_on_the_goal_is_never_treated_as_fixed(make_scene):
    scene = make_scene(obstacles="  - {name: g, pose: [1.5, 0.3, 0], "
                                 "geometry: [!Disc {radius: 0.2}]}")
    esc = Escalation()
    for _ in range(3):
        esc.escalate(scene, ["g"])
    assert esc.fixed == set()
    assert esc.raised["g"] == RAISE ** 3 * scene.weights.M_i
