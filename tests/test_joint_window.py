"""Tests for ``mdmp_drake.joint_window``: the steps the joint polish optimises, the rest held at
the seed."""

import numpy as np
import pytest

import mdmp_drake.joint as joint
import mdmp_drake.joint_window as mut
from mdmp_drake import scenes, solve
from mdmp_drake.polish_program import OBSTACLE_MARGIN
from mdmp_drake.world import OBSTACLE, World

#: Dense poses per step in the check of the held steps: the steps of these scenes move a robot
#: point at most ~0.12 m, so neighbouring dense poses are under 1 mm apart (a closer approach
#: between them is missed by at most half that, far below the clearance the check asks).
DENSE = 200


def test_runs_and_pinned_knots():
    assert mut.runs({0, 1, 2, 5, 7, 8}) == [(0, 3), (5, 6), (7, 9)]
    assert mut.runs(set()) == []
    window = np.zeros(10, bool)
    window[[0, 1, 2, 5, 7, 8]] = True
    # Knots 3 and 5, 6, 7, 9 end runs; knot 0 is the start, knot 10 the goal.
    assert mut.pinned_knots(window) == [3, 5, 6, 7, 9]


def test_grow_window_pads_and_moves_pinned_knots_off_contacts():
    T = 20
    clear = np.ones(T + 1)
    assert mut.grow_window({10}, T, clear, 0.5) == set(range(10 - mut.WINDOW_PAD,
                                                               11 + mut.WINDOW_PAD))
    # The knot the padded run would end on is too close to something: the run grows past it.
    end = 11 + mut.WINDOW_PAD
    clear[end] = 0.1
    T = end + 1 + mut.HOLD_LEAST
    clear = np.r_[clear, np.ones(T + 1 - len(clear))]
    assert mut.grow_window({10}, T, clear, 0.5) == set(range(10 - mut.WINDOW_PAD, end + 1))
    # A held run shorter than HOLD_LEAST joins the window.
    assert mut.grow_window({10}, T - 1, clear, 0.5) == set(range(10 - mut.WINDOW_PAD, T - 1))
    assert mut.grow_window({0}, T, np.zeros(T + 1), 0.5) == set(range(T))


def test_near_steps_count_the_step_motion():
    free = np.array([1.0, 0.06, 1.0, 1.0])
    motion = np.array([0.0, 0.0, 0.3])
    assert mut.near_steps(free, motion, 0.05) == set()
    free[3] = 0.1  # within m_2 / 2 = 0.15 of the last step
    assert mut.near_steps(free, motion, 0.05) == {2}
    assert mut.near_steps(free, motion, 0.07) == {0, 1, 2}


def _seed(name):
    """The joint polish's input in the solve of ``name`` (seed 0) and the solve's result."""
    seen = {}
    polish = joint.joint_polish

    def record(scene, system, X, U, d, **kwargs):
        seen["input"] = (np.array(X), np.array(U), dict(d))
        seen["result"] = polish(scene, system, X, U, d, **kwargs)
        return seen["result"]

    return seen, record


@pytest.mark.parametrize("name", ["ias"])
def test_held_steps_stay_clear_of_the_displaced_obstacles(monkeypatch, name):
    # The joint polish's own result: its window is part of the path (ias: the final turn is
    # held), the held steps keep the seed's controls, and over them the robot, interpolated
    # densely, is clear of every free obstacle where the result puts it by OBSTACLE_MARGIN
    # (``steps_needed`` asks that of the knots with the step's motion on top).
    import mdmp_drake.pipeline as pipeline

    seen, record = _seed(name)
    monkeypatch.setattr(pipeline, "joint_polish", record)
    solve_on, used = joint._solve_on, []

    def recorded(*args, **kwargs):
        out = solve_on(*args, **kwargs)
        used.append(out[1].steps)
        return out

    monkeypatch.setattr(joint, "_solve_on", recorded)
    scene = scenes.load(name)
    solve(scene, seed=0)
    _, U0, _ = seen["input"]
    r = seen["result"]
    assert r.success, r.message
    held = [k for k in range(len(U0)) if k not in used[-1]]
    assert held, "the window should be part of the path here"
    np.testing.assert_array_equal(r.controls[held], U0[held])
    index = {o.name: i for i, o in enumerate(scene.obstacles)}
    free = {index[n] for n in r.displacements}
    world = World(scene, robot_copies=1, obstacle_pairs=False)
    world.set_displacements({index[n]: v for n, v in r.displacements.items()})
    worst = np.inf
    for k in held:
        for a in np.linspace(0.0, 1.0, DENSE + 1):
            world.set_robot_pose((1 - a) * r.trajectory[k] + a * r.trajectory[k + 1])
            for c in world.robot_contacts(0.05):
                if c.b.kind == OBSTACLE and c.b.index in free:
                    worst = min(worst, c.distance)
    assert worst >= OBSTACLE_MARGIN


def test_a_free_obstacle_moved_onto_a_held_step_is_found():
    # One free obstacle of the default scene pushed onto the path's knots: every held step it
    # reaches is needed, and none it does not.
    scene = scenes.load("ias")
    T = 30
    X = np.c_[np.linspace(scene.start[0], scene.goal[0], T + 1),
              np.linspace(scene.start[1], scene.goal[1], T + 1), np.zeros(T + 1)]
    i = next(j for j, o in enumerate(scene.obstacles) if o.mode == "translate")
    world = World(scene, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=False,
                  obstacles=[i])
    far = {i: np.array([50.0, 50.0])}
    assert mut.steps_needed(world, X, far, set(), {i}, 0.3) == set()
    onto = {i: X[12, :2] - np.asarray(scene.obstacles[i].pose[:2])}
    needed = mut.steps_needed(world, X, onto, set(), {i}, 0.3)
    assert {11, 12} <= needed and len(needed) < T
    assert mut.steps_needed(world, X, onto, needed, {i}, 0.3) == set()


def test_held_runs_are_the_held_steps_next_to_a_pin():
    window = {5, 6, 7, 12, 13}
    assert mut.held_runs({5}, window, 20) == {0, 1, 2, 3, 4}
    assert mut.held_runs({8}, window, 20) == {8, 9, 10, 11}
    assert mut.held_runs({14}, window, 20) == set(range(14, 20))
    assert mut.held_runs(set(), window, 20) == set()


def test_a_binding_pin_frees_its_held_steps():
    # doorway's joint polish shifts the whole path by about 0.2 m to pass the door: the pins of
    # the seed's window bind, and the program solved again over the whole path gets the result
    # the program without a window gets (0.433; 0.597 with the pins held).
    result = solve(scenes.load("doorway"), seed=0)
    joint_record = result.refinement.joint
    assert joint_record.kept, result.message
    assert "window 49 of 49 steps" in joint_record.message
    assert joint_record.sum_d < 0.45
