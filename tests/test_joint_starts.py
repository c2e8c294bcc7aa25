"""The multi-start of the joint polish (mdmp_drake.joint_starts, refinement.joint_starts)."""

import dataclasses as dc

import numpy as np
import pytest

from mdmp_drake import joint_starts as mut
from mdmp_drake.cli import JOINT_STARTS_RANGE, main
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.planning import robot_system
from mdmp_drake.result import FEASIBLE, Result
from mdmp_drake.scene import FIELD_RANGES, Refinement, SceneError
from mdmp_drake.verify import verify

#: A 1.15 m high corridor with a disc of radius 0.3 just below the straight line from start to
#: goal. The robot (a disc of radius 0.2) cannot pass either side without pushing it: above
#: needs the disc's centre at y <= 0.5 - 0.2 - 0.2 - 0.3 = -0.2 (a push of 0.18 m), below at
#: y >= -0.65 + 0.4 + 0.3 = 0.05 (a push of 0.07 m). The planning phase's overlap penalty
#: pushes the robot up, away from the disc's centre, so the pipeline takes the dear side.
EXPENSIVE_SIDE = """
name: expensive_side
robot: {model: dct, geometry: [!Disc {radius: 0.2}]}
start: [-2.0, 0.0, 0.0]
goal: [2.0, 0.0, 0.0]
workspace: [-2.5, 2.5, -0.65, 0.5]
planner: {goal_angle_tolerance: 3.2}
obstacles:
  - {name: disc, mode: translate, pose: [0.0, -0.02, 0.0], geometry: [!Disc {radius: 0.3}]}
"""
#: The pushes of the disc each side, from the geometry above (m).
DEAR_PUSH, CHEAP_PUSH = 0.18, 0.07
#: How far above the geometric push a polished displacement may end: the polishes keep
#: OBSTACLE_MARGIN-sized clearances and the joint program's sample clearance (a few mm).
PUSH_SLACK = 0.01


@pytest.fixture(scope="module")
def scene():
    return load_scene_string(EXPENSIVE_SIDE, source="<expensive_side>")


@pytest.fixture(scope="module")
def single(scene) -> Result:
    return solve(scene, joint_starts=1)


@pytest.fixture(scope="module")
def two(scene) -> Result:
    return solve(scene, joint_starts=2)


def test_pipeline_alone_pushes_the_disc_the_dear_way(single):
    assert single.status == FEASIBLE
    assert single.displacements()["disc"][1] < 0  # pushed down, under the path
    assert DEAR_PUSH <= single.sum_d <= DEAR_PUSH + PUSH_SLACK
    assert single.refinement.joint_starts == []


def test_joint_starts_find_the_cheap_side_verified(scene, single, two):
    assert two.status == FEASIBLE
    assert verify(scene, two.trajectory, two.displacements()).feasible
    assert two.displacements()["disc"][1] > 0  # pushed up, the path below it
    assert CHEAP_PUSH <= two.sum_d <= CHEAP_PUSH + PUSH_SLACK < single.sum_d
    kept = [r for r in two.refinement.joint_starts if r.kept]
    assert len(kept) == 1 and kept[0].success and kept[0].sum_d == pytest.approx(two.sum_d)
    assert "joint starts: route 1 kept" in two.message
    # The kept path has its own number of steps; the times follow it.
    assert len(two.times) == len(two.trajectory) == len(two.controls) + 1
    assert two.times[1] == pytest.approx(scene.robot.time_step)


def test_same_seed_same_result(scene, two):
    again = solve(scene, joint_starts=2)
    assert again.sum_d == two.sum_d
    assert np.array_equal(again.trajectory, two.trajectory)
    a = mut.seed_paths(scene, np.asarray(two.trajectory), 9, seed=3)
    b = mut.seed_paths(scene, np.asarray(two.trajectory), 9, seed=3)
    c = mut.seed_paths(scene, np.asarray(two.trajectory), 9, seed=4)
    assert [label for label, _ in a] == [label for label, _ in b]
    assert all(np.array_equal(p, q) for (_, p), (_, q) in zip(a, b, strict=True))
    shifted = [k for k, (label, _) in enumerate(a) if "shifted" in label]
    assert shifted, "nine seeds include shifted copies"
    assert not any(np.array_equal(a[k][1], c[k][1]) for k in shifted)


def test_only_verified_outcomes_are_kept(scene, single):
    """A check that rejects every plan leaves nothing to keep; one that accepts the plans keeps
    the best, and each outcome's verdict is the check's."""
    args = (scene, robot_system(scene), np.asarray(single.trajectory),
            np.asarray(single.controls),
            {n: np.asarray(d) for n, d in single.displacements().items() if any(d)}, 2)
    none = mut.joint_starts(*args, seed=0, check=lambda X, d: False)
    assert none.kept is None and not any(r.success or r.kept for r in none.records)
    assert "the other start did not beat" in none.message and "(not verified)" in none.message
    found = mut.joint_starts(*args, seed=0,
                             check=lambda X, d: verify(scene, X, d).feasible)
    assert found.kept is not None and found.kept.verified
    assert verify(scene, found.kept.trajectory, found.kept.displacements).feasible


@pytest.mark.parametrize("value", ["-1", "65", "2.5", "yes", "'4'"])
def test_bad_values_refused_naming_the_field(make_scene, value):
    with pytest.raises(SceneError, match=r"refinement\.joint_starts"):
        make_scene(extra=f"refinement: {{joint_starts: {value}}}")


def test_bad_arguments_refused(make_scene, capsys):
    assert FIELD_RANGES[Refinement]["joint_starts"] == JOINT_STARTS_RANGE
    assert mut.MAX_STARTS == JOINT_STARTS_RANGE[1]
    for bad in (-1, 65, 2.5, True):
        with pytest.raises(ValueError, match="joint_starts must be an integer in"):
            solve(make_scene(), joint_starts=bad)
    with pytest.raises(SystemExit) as e:
        main(["solve", "one_obstacle", "--joint-starts", "65"])
    assert e.value.code == 2
    assert "--joint-starts must be 0 to 64, got 65" in capsys.readouterr().err


def test_zero_and_one_are_the_single_joint_polish(scene, single):
    zero = solve(scene, joint_starts=0)
    assert zero.sum_d == single.sum_d and zero.refinement.joint_starts == []


def test_a_seed_whose_joint_polish_fails_still_gives_its_verified_plan(scene, monkeypatch):
    """A holonomic result that the robot follows is a plan itself: where the joint polish
    fails on it, the seed's own plan and the displacement polish on its path remain."""
    from mdmp_drake import global_joint
    from mdmp_drake.joint import JointResult

    system = robot_system(scene)
    hp = global_joint.HolonomicProgram(scene, system)
    h = hp.solve(hp.start_guess(0, 0))
    assert h.feasible and h.displacements
    s = global_joint.as_seed(scene, system, np.array([scene.start, scene.goal], float), h)
    assert s.plan is not None

    def failing(scene, system, X, U, d, **kw):
        return JointResult(False, "forced failure", X, U, d, "none", 0.0)

    monkeypatch.setattr(mut, "joint_polish", failing)
    o = mut.run_seed(scene, system, s, lambda X, d: verify(scene, X, d).feasible)
    assert o.verified and "of the seed's path" in o.message, o.message
    assert verify(scene, o.trajectory, o.displacements).feasible
    # The polish on the seed's path keeps the seed's clearances or tighter ones (the NLP's
    # margins are a millimetre or two above the polish's): never above the seed's sum d.
    assert o.sum_d <= h.sum_d + 1e-9
    assert CHEAP_PUSH <= o.sum_d <= DEAR_PUSH + PUSH_SLACK
    # Without a plan the same failure leaves nothing verified.
    bare = mut.run_seed(scene, system, dc.replace(s, plan=None),
                        lambda X, d: verify(scene, X, d).feasible)
    assert not bare.verified and "forced failure" in bare.message
