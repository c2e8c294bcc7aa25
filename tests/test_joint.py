"""Tests for ``mdmp_drake.joint``: the robot-clearance plants per group of steps."""

import numpy as np
import pytest

import mdmp_drake.joint as mut
from mdmp_drake import scenes, solve

#: Relative tolerance on sum d between groupings. The constraints are the same functions (an
#: obstacle left out of a group's plant is beyond the constraint's influence), so only the
#: order of floating-point operations differs; the solve ends on its iteration limit, where
#: that shows in the last digits (1.5e-6 relative on sofa).
SAME_SUM = 1e-4


@pytest.mark.parametrize("name", ["doorway", "sofa"])
def test_grouped_plants_give_the_result_of_one_plant(monkeypatch, name):
    sums = []
    for steps in (2, 10**6):  # many small plants, then one plant over the whole path
        monkeypatch.setattr(mut, "GROUP_STEPS", steps)
        result = solve(scenes.load(name), seed=0)
        assert result.feasible, result.message
        assert result.refinement.joint.kept, result.message
        sums.append(result.refinement.joint.sum_d)  # the joint polish's own result
    assert sums[0] == pytest.approx(sums[1], rel=SAME_SUM)


def test_the_seed_groups_hold_what_their_samples_reach():
    # A path across the default scene with random displacements: each group of the seed holds
    # every obstacle its samples reach (GROUP_REACH is slack beyond the constraint's reach), and
    # only a small part of the scene.
    scene = scenes.load("ias")
    rng = np.random.default_rng(0)
    T = 40
    X = np.c_[np.linspace(scene.start[0], scene.goal[0], T + 1),
              np.linspace(scene.start[1], scene.goal[1], T + 1), np.zeros(T + 1)]
    d = {i: rng.normal(0, 0.1, 2) for i, o in enumerate(scene.obstacles)
         if o.mode == "translate" and rng.uniform() < 0.5}
    margin = 0.002
    seed = mut._seed_reach(scene, X, d, margin)
    every = set(range(len(scene.obstacles)))
    needed = mut._groups(scene, X, d, margin + mut.INFLUENCE, every)
    assert len(seed.groups) == -(-T // mut.GROUP_STEPS)
    assert all(b <= a for a, b in zip(seed.groups, needed, strict=True))
    assert any(needed) and max(len(g) for g in seed.groups) < len(scene.obstacles) / 2
    assert seed.covers(mut._Reach(seed.members, needed))
    assert not mut._Reach(set(), [set()] * len(needed)).covers(seed)


@pytest.mark.parametrize(("name", "improving"), [("doorway", True), ("one_obstacle", False)])
def test_a_result_not_improving_on_its_seed_is_not_solved_again(monkeypatch, name, improving):
    # Every result is made to reach beyond its program's plants, so the joint polish would
    # solve again on grown sets; the stop rule does that only for a result whose sum d is below
    # its seed's (doorway: 0.598 -> 0.433; one_obstacle: 0.1022 -> 0.1042, never kept).
    calls = []
    solve_on, reach_of = mut._solve_on, mut._reach_of

    def counted(*args, **kwargs):
        calls.append(1)
        return solve_on(*args, **kwargs)

    def beyond(scene, r, clearance, index):
        every = set(range(len(scene.obstacles)))
        needed = reach_of(scene, r, clearance, index)
        return mut._Reach(needed.members | every, [g | every for g in needed.groups])

    monkeypatch.setattr(mut, "_solve_on", counted)
    monkeypatch.setattr(mut, "_reach_of", beyond)
    result = solve(scenes.load(name), seed=0)
    joint = result.refinement.joint
    assert result.feasible and joint.success, result.message
    assert len(calls) == (2 if improving else 1)
    assert (mut.NOT_IMPROVING in joint.message) is not improving
    assert joint.kept is improving
