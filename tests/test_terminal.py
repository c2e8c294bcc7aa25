"""The terminal phase: a robot at the goal's position converges its heading by a final turn in
place through its own step, on every robot model."""

import math

import numpy as np
import pytest
from mdmp_drake.systems import RobotParams, make_robot

from mdmp_drake import verify
from mdmp_drake.geometry import wrap_angle
from mdmp_drake.pipeline import solve
from mdmp_drake.planning import PlanningOptions, plan, robot_system
from mdmp_drake.terminal import HEADING_TOL, final_turn, heading_fixed, turn_input, turn_steps

#: No heading term in the planning cost: the receding horizon brings the robot to the goal's
#: position with its start heading, which is a quarter turn off the goal's.
NO_HEADING_PULL = "weights: {M_x: [1, 1, 0], M_g: [100, 100, 0]}"
QUARTER = "[1.0, 0, 1.5707963]"
POINT_WEIGHTS = "weights: {M_u: [1, 1]}"


def _turning_scene(make_scene, model: str, extra_planner: int | None = None, **kw):
    cap = f"\nplanner: {{max_steps: {extra_planner}}}" if extra_planner else ""
    return make_scene(model=model, start="[-1.0, 0, 0]", goal=QUARTER,
                      extra=NO_HEADING_PULL + cap, **kw)


@pytest.mark.parametrize("model", ["dct", "body_velocity"])
def test_robot_arriving_with_a_wrong_heading_turns_in_place(model, make_scene):
    scene = _turning_scene(make_scene, model)
    p = plan(scene)
    assert p.status == "reached", p.message
    assert "final turn in place" in p.message
    turns = [k for k, s in enumerate(p.steps) if s.solver == "turn"]
    assert turns, "the goal heading came from the final turn"
    first = turns[0]
    T = p.trajectory
    # The turn keeps the position (exactly: the turn input alone moves nothing) ...
    assert np.array_equal(T[first:, :2], np.repeat(T[first:first + 1, :2], len(T) - first, 0))
    # ... and ends on the goal heading, within the turn's own stopping tolerance.
    assert abs(wrap_angle(T[-1, 2] - scene.goal[2])) <= HEADING_TOL
    lo, hi = scene.control_limits()
    assert np.all(p.controls >= np.asarray(lo)) and np.all(p.controls <= np.asarray(hi))


@pytest.mark.parametrize("model", ["dct", "body_velocity"])
def test_final_turn_plan_is_verified_feasible(model, make_scene):
    scene = _turning_scene(make_scene, model)
    r = solve(scene)
    assert r.status == "feasible", r.message
    assert verify(scene, r.trajectory, r.displacements()).feasible


@pytest.mark.parametrize("model", ["dct", "body_velocity"])
def test_final_turn_starts_on_arrival_when_the_step_cap_is_near(model, make_scene):
    """With steps enough for the arrival and the turn but not for a stall window after the
    arrival, the turn starts at the first state within planner.goal_tolerance of the goal's
    position (not when a stall window ends, after the cap) and the plan reaches the goal."""
    uncapped = _turning_scene(make_scene, model)
    T = plan(uncapped).trajectory
    goal = np.asarray(uncapped.goal)
    arrived = np.flatnonzero(np.hypot(*(T[:, :2] - goal[:2]).T) <= uncapped.planner.goal_tolerance)
    first = int(arrived[0])
    need = turn_steps(robot_system(uncapped), T[first], goal[2])
    assert need > 0
    cap = first + need + 2
    assert cap - first < PlanningOptions().stall_window, "the stall window ends after the cap"
    scene = _turning_scene(make_scene, model, extra_planner=cap)
    p = plan(scene)
    assert p.status == "reached", p.message
    turns = [k for k, s in enumerate(p.steps) if s.solver == "turn"]
    assert turns and turns[0] == first, "the turn starts on arrival"
    assert len(p.controls) <= cap
    assert abs(wrap_angle(p.trajectory[-1, 2] - scene.goal[2])) <= HEADING_TOL


def test_turn_steps_at_the_limit():
    system = make_robot("dct", RobotParams(0.1, lower=(-0.1, -0.05, -0.3),
                                           upper=(0.1, 0.05, 0.3)))
    assert turn_steps(system, np.zeros(3), 1.2) == 4
    assert turn_steps(system, np.zeros(3), -0.61) == 3
    assert turn_steps(system, np.array([0, 0, 0.5]), 0.5) == 0
    assert turn_steps(make_robot("point", RobotParams(0.1)), np.zeros(3), 1.0) is None


def test_point_robot_that_cannot_turn_fails_with_the_cause(make_scene):
    scene = make_scene(model="point", start="[-1.0, 0, 0]", goal=QUARTER,
                       extra=POINT_WEIGHTS)
    p = plan(scene)
    assert p.status == "stalled"
    assert "keeps its heading" in p.message
    assert "unreachable" not in p.message
    assert len(p.trajectory) == 1, "no step is planned towards a heading the model cannot take"


def test_point_robot_with_the_goal_heading_reaches(make_scene):
    scene = make_scene(model="point", start="[-1.0, 0, 0.3]", goal="[1.0, 0, 0.3]",
                       extra=POINT_WEIGHTS)
    p = plan(scene)
    assert p.status == "reached", p.message


def test_turn_input_of_each_model():
    h = 0.1
    dct = turn_input(make_robot("dct", RobotParams(h)), np.zeros(3))
    body = turn_input(make_robot("body_velocity", RobotParams(h)), np.zeros(3))
    assert dct is not None and dct.index == 2 and dct.rate == pytest.approx(1.0)
    assert body is not None and body.index == 2 and body.rate == pytest.approx(h)
    point = make_robot("point", RobotParams(h))
    assert turn_input(point, np.zeros(3)) is None
    assert heading_fixed(point, np.zeros(3))


def test_turn_input_needs_zero_inside_the_other_limits():
    """A robot that must always drive forward cannot turn in place."""
    system = make_robot("body_velocity", RobotParams(0.1, lower=(0.1, -0.5, -1.5),
                                                     upper=(1.0, 0.5, 1.5)))
    assert turn_input(system, np.zeros(3)) is None
    t = final_turn(system, np.zeros(3), 1.0, max_steps=100, spacing=0.01, clear=lambda q: True)
    assert not t.ok and "cannot turn in place" in t.message


def test_blocked_short_way_turns_the_long_way():
    system = make_robot("dct", RobotParams(0.1, lower=(-0.1, -0.05, -0.3),
                                           upper=(0.1, 0.05, 0.3)))
    # Headings in (0.2, 1.0) are blocked: a turn from 0 to 1.2 must go round through -pi.
    t = final_turn(system, np.zeros(3), 1.2, max_steps=100, spacing=0.01,
                   clear=lambda q: not 0.2 < q[2] < 1.0)
    assert t.ok, t.message
    assert t.states[-1][2] == pytest.approx(1.2 - 2 * math.pi, abs=HEADING_TOL)
    assert all(abs(u[2]) <= 0.3 for u in t.controls)
    assert math.ceil((2 * math.pi - 1.2) / 0.3) == len(t.states)


def test_turn_blocked_both_ways_names_the_cause():
    system = make_robot("dct", RobotParams(0.1))
    t = final_turn(system, np.zeros(3), 1.2, max_steps=100, spacing=0.01,
                   clear=lambda q: abs(q[2]) < 0.5)
    assert not t.ok and "block the final turn" in t.message and not t.states


def test_turn_longer_than_the_step_cap_is_reported():
    system = make_robot("dct", RobotParams(0.1, lower=(-0.1, -0.05, -0.1),
                                           upper=(0.1, 0.05, 0.1)))
    t = final_turn(system, np.zeros(3), 1.5, max_steps=3, spacing=0.01, clear=lambda q: True)
    assert not t.ok and "planner.max_steps" in t.message and len(t.states) == 3


def test_l_shaped_robot_turn_is_blocked_by_a_wall_near_the_goal(make_scene):
    """An L-shaped robot at the goal with a fixed wall inside its turning circle: the cause is the
    blocked turn, never an unreachable goal."""
    scene = make_scene(
        robot="[!Disc {radius: 0.15}, !Box {size: [0.8, 0.1], offset: [0.35, 0.0, 0.0]}]",
        model="dct", start="[-1.2, 0, 0]", goal="[0.6, 0, 1.5707963]", extra=NO_HEADING_PULL,
        obstacles="  - {name: wall, mode: fixed, pose: [0.6, 0.45, 0], "
                  "geometry: [!Box {size: [2.0, 0.2]}]}\n"
                  "  - {name: wall2, mode: fixed, pose: [0.6, -0.45, 0], "
                  "geometry: [!Box {size: [2.0, 0.2]}]}")
    p = plan(scene)
    assert p.status == "stalled", p.message
    assert "block the final turn" in p.message
    assert "unreachable" not in p.message
