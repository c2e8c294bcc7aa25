"""Small robots and small maps plan as large ones do: the planner's tolerances follow the
robot's scale (``mdmp_drake.scale``), and equal their absolute values on every bundled scene."""

from pathlib import Path

import numpy as np
import pytest

import mdmp_drake.scale as mut
from mdmp_drake import guide, joint, pipeline, planning, polish_program, scenes, solve, verify
from mdmp_drake.generate import clutter_scene, scaled_scene
from mdmp_drake.loader import load_scene
from mdmp_drake.planning import robot_system
from mdmp_drake.terminal import Turn
from mdmp_drake.transcription import sample_gap, step_reach
from mdmp_drake.world import centred_disc_radius, geometry_extent

#: The bundled scenes whose results must stay bit-identical, and the benchmark clutter.
BUNDLED = [*scenes.names(), "clutter35"]


def _load(name: str):
    return clutter_scene(35) if name == "clutter35" else scenes.load(name)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenes_keep_every_absolute_tolerance(name):
    scene = _load(name)
    scale = mut.robot_scale(scene)
    assert scale >= mut.REFERENCE_SCALE, (name, scale)
    assert mut.scale_factor(scale) == 1.0
    for absolute in (0.05, 2e-3, 1e-3, 0.1, 0.25):
        assert mut.scaled(absolute, scale) == absolute


@pytest.mark.parametrize("name", ["ias", "rotation_discs", "ias_lshape_short", "clutter35"])
def test_robot_step_is_the_planners_step_reach(name):
    scene = _load(name)
    assert mut.robot_step(scene) == step_reach(robot_system(scene), scene.robot.time_step)


def test_scale_factor_shrinks_in_proportion_below_the_reference():
    assert mut.scale_factor(mut.REFERENCE_SCALE / 10) == pytest.approx(0.1, rel=1e-15)
    assert mut.scaled(0.05, mut.REFERENCE_SCALE / 100) == pytest.approx(5e-4, rel=1e-15)
    assert mut.scale_factor(10.0) == 1.0
    assert mut.scale_factor(float("nan")) == 1.0
    assert mut.scale_factor(0.0) == 1.0


#: A one-disc scene file without a goal tolerance; RADIUS and SPEED filled in.
_BARE = """
name: bare
robot: {{model: point, geometry: [!Disc {{radius: {radius}}}],
        limits: {{lower: [{lo}, {lo}], upper: [{hi}, {hi}]}}}}
start: [0.0, 0.0, 0.0]
goal: [0.5, 0.0, 0.0]
workspace: [-1.0, 1.0, -1.0, 1.0]
"""


@pytest.mark.parametrize("radius, speed", [(0.2, 1.0), (1e-3, 1.0), (0.2, 1e-3), (1e-3, 1e-3),
                                           (1e-3, 0.05)])
def test_default_goal_tolerance_follows_the_planners_scale(radius, speed):
    """One rule of scale: a scene file without planner.goal_tolerance gets GOAL_TOLERANCE at
    the robot's scale (the larger of its size and its step), the rule every planner tolerance
    follows; a small robot that steps far keeps the full tolerance."""
    from mdmp_drake.loader import load_scene_string

    scene = load_scene_string(_BARE.format(radius=radius, lo=-speed, hi=speed), warn=False)
    scale = max(radius, speed * scene.robot.time_step * np.sqrt(2))
    assert mut.robot_scale(scene) == pytest.approx(scale, rel=1e-12)
    assert scene.planner.goal_tolerance == mut.scaled(mut.GOAL_TOLERANCE, mut.robot_scale(scene))
    assert scene.planner.goal_tolerance == pytest.approx(
        mut.GOAL_TOLERANCE * min(1.0, scale / mut.REFERENCE_SCALE), rel=1e-12)


@pytest.mark.parametrize("name", BUNDLED)
def test_robot_extent_is_the_worlds_extent(name):
    """The scale's extent (computed in ``mdmp_drake.scene`` without Drake) is the geometry's."""
    scene = _load(name)
    assert mut.robot_extent(scene) == geometry_extent(scene.robot.geometry)


# ------------------------------------------------------------------------------------------------
# The tolerances in use equal the absolute constants on the bundled scenes
# ------------------------------------------------------------------------------------------------


def _old_cell(scene) -> float:
    """The guide's cell size as main computed it, with absolute bounds."""
    r = guide.blocking_radius(scene.robot.geometry)
    xmin, xmax, ymin, ymax = scene.workspace
    side = max(xmax - xmin, ymax - ymin)
    cell = min(max(guide.CELL_FRACTION * r, guide.CELL_MIN), guide.CELL_MAX, side / 8)
    return max(cell, side / guide.MAX_CELLS_PER_SIDE)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_guides_and_snap_keep_their_absolute_values(name):
    scene = _load(name)
    field = guide.Guide.build(scene)
    assert field.sight_margin == guide.SIGHT_MARGIN
    assert field.cell == _old_cell(scene)
    assert pipeline.snap_tolerance(scene) == pipeline.SNAP_TOL


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_planner_programs_keep_their_absolute_values(name):
    scene = _load(name)
    rhp = planning.RecedingHorizonProgram(scene)
    assert mut.scale_factor(rhp.scale) == 1.0  # SYMMETRY_BREAK, stall_progress, turn spacing
    assert rhp.margin == planning.FIXED_MARGIN
    assert rhp.feasibility_tol == planning.FEASIBILITY_TOL
    if rhp.fixed_constraint is None:
        return
    extent = geometry_extent(scene.robot.geometry)
    assert rhp.fixed_influence == max(0.3, 0.25 * extent)
    reach, r = rhp._reach(), centred_disc_radius(scene.robot.geometry)
    gap = (reach / 4 if r is not None and reach / 4 >= r else
           sample_gap(scene.robot.geometry, reach / 2, other=planning.NON_DISC_GAP_CAP))
    assert rhp.fixed_margin == planning.FIXED_MARGIN + gap


def test_planner_tolerances_on_a_bundled_scene_and_at_a_hundredth_of_its_size():
    scene = scenes.load("one_obstacle")
    rhp = planning.RecedingHorizonProgram(scene)
    assert rhp.margin == planning.FIXED_MARGIN
    assert rhp.feasibility_tol == planning.FEASIBILITY_TOL
    small = planning.RecedingHorizonProgram(scaled_scene(scene, 0.01))
    factor = mut.scale_factor(mut.robot_scale(scaled_scene(scene, 0.01)))
    assert factor == pytest.approx(0.02, rel=1e-12)  # scale 2 mm (the robot's radius)
    assert small.margin == pytest.approx(planning.FIXED_MARGIN * factor, rel=1e-12)
    assert small.feasibility_tol == pytest.approx(planning.FEASIBILITY_TOL * factor, rel=1e-12)


# ------------------------------------------------------------------------------------------------
# Scaled scenes
# ------------------------------------------------------------------------------------------------


def test_scaled_scene_scales_every_length_and_keeps_the_angles():
    scene = scenes.load("one_obstacle")
    small = scaled_scene(scene, 0.1)
    assert small.robot.geometry[0].radius == pytest.approx(0.1 * scene.robot.geometry[0].radius)
    np.testing.assert_allclose(small.workspace, 0.1 * np.asarray(scene.workspace), rtol=1e-15)
    np.testing.assert_allclose(small.goal, np.asarray(scene.goal) * [0.1, 0.1, 1], rtol=1e-15)
    hi = scene.control_limits()[1]
    np.testing.assert_allclose(small.control_limits()[1], hi * [0.1, 0.1, 1], rtol=1e-15)
    assert small.planner.goal_tolerance == pytest.approx(0.1 * scene.planner.goal_tolerance)
    assert small.weights.M_g[2] == pytest.approx(0.01 * scene.weights.M_g[2])
    back = scaled_scene(small, 10.0)
    np.testing.assert_allclose(back.obstacles[0].pose, scene.obstacles[0].pose, rtol=1e-14)
    with pytest.raises(ValueError, match="positive finite"):
        scaled_scene(scene, 0.0)


#: Relative difference allowed between the sum d of a scaled scene (divided by the factor) and
#: the original's. Every length of the planner and of the polishes follows the robot's scale,
#: so what remains is the planning phase: its early-stopped SNOPT steps are not invariant to
#: the scale of the heading terms (their weights scale by s^2 while the heading does not), and
#: the executed paths differ by a few percent (one_obstacle: y 0.1020 at scale 1, 0.1040 at 0.1
#: and 0.01). Measured: one_obstacle 0.1044, 0.1044, 0.1061 at s = 0.1, 0.01, 0.001 against
#: 0.1022 (3.8 % at most); with the polishes' lengths absolute it was 0.1250 at 0.01 and
#: infeasible at 0.001.
SUM_D_RTOL = 0.05


@pytest.mark.parametrize("factor", [0.1, 0.01, 0.001])
def test_scaled_one_obstacle_solves_as_the_original(factor):
    scene = scenes.load("one_obstacle")
    original = solve(scene, seed=0)
    small = scaled_scene(scene, factor)
    result = solve(small, seed=0)
    assert result.status == original.status == "feasible"
    assert result.moved == original.moved
    assert verify(small, result.trajectory, result.displacements()).feasible
    assert abs(result.sum_d / factor - original.sum_d) <= SUM_D_RTOL * original.sum_d, (
        result.sum_d, factor)


#: Relative difference allowed for doorway and planar_bar at a hundredth of their size, whose
#: joint polish runs (SUM_D_RTOL's reason; measured 0.29 % and 0.31 %: 0.43298 against 0.43174,
#: 0.07351 against 0.07374). With the joint polish's lengths absolute, doorway's was rejected by
#: the verifier there (sum d / s 0.588).
JOINT_SUM_D_RTOL = 0.02


@pytest.mark.parametrize("name", ["doorway", "planar_bar"])
def test_scaled_scene_keeps_its_joint_polish(name):
    scene = scenes.load(name)
    original = solve(scene, seed=0)
    small = scaled_scene(scene, 0.01)
    result = solve(small, seed=0)
    assert result.status == original.status == "feasible"
    assert verify(small, result.trajectory, result.displacements()).feasible
    assert original.refinement.joint.kept and result.refinement.joint.kept, (
        result.refinement.joint.message)
    assert abs(result.sum_d / 0.01 - original.sum_d) <= JOINT_SUM_D_RTOL * original.sum_d, (
        result.sum_d)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_polish_lengths_keep_their_absolute_values(name):
    """The refinement's, the displacement polish's and the joint polish's lengths equal their
    absolute constants (bit for bit) on every bundled scene."""
    scene = _load(name)
    assert polish_program.obstacle_margin(scene) == polish_program.OBSTACLE_MARGIN
    assert polish_program.polish_slack(scene) == polish_program.POLISH_SLACK
    assert polish_program.polish_eps(scene) == polish_program.POLISH_EPS
    assert joint.joint_lengths(scene) == joint.JointLengths(
        polish_program.OBSTACLE_MARGIN, polish_program.POLISH_SLACK, joint.SWEPT_GAP,
        joint.PAIR_DISTANCE, joint.INFLUENCE, joint.PATH_REACH)


def test_polish_lengths_at_a_hundredth_of_the_size():
    """At a hundredth of one_obstacle's size (robot scale 0.1118 m -> 1.118 mm) every length
    is a hundredth of 1.118 times its absolute value; a rotation's smoothing stays in rad."""
    scene = scaled_scene(scenes.load("one_obstacle"), 0.01)
    factor = mut.scale_factor(mut.robot_scale(scene))
    assert factor == pytest.approx(0.01 * mut.robot_scale(scenes.load("one_obstacle"))
                                   / mut.REFERENCE_SCALE, rel=1e-12)
    assert polish_program.obstacle_margin(scene) == pytest.approx(
        polish_program.OBSTACLE_MARGIN * factor, rel=1e-15)
    lengths = joint.joint_lengths(scene)
    assert lengths.influence == pytest.approx(joint.INFLUENCE * factor, rel=1e-15)
    assert lengths.pair_distance == pytest.approx(joint.PAIR_DISTANCE * factor, rel=1e-15)
    cost = polish_program.DisplacementCost(scene, [0])
    assert np.sqrt(cost.smoothing[0]) == pytest.approx(polish_program.POLISH_EPS * factor,
                                                       rel=1e-12)


# ------------------------------------------------------------------------------------------------
# namosim's minimal_nav_only: a 7 cm robot, no movable obstacle
# ------------------------------------------------------------------------------------------------

MINIMAL_NAV_ONLY = Path(__file__).parent / "data" / "scenes" / "namosim_minimal_nav_only.yaml"


def test_guide_aims_at_the_goal_not_at_its_cells_centre():
    scene = load_scene(MINIMAL_NAV_ONLY)
    field = guide.Guide.build(scene)
    goal = np.asarray(scene.goal[:2])
    assert not field.in_sight(goal + np.array([0.0, 0.03]), goal)  # a wall within the sight margin
    near = goal + np.array([0.0, 0.025])  # where main's planner stopped, at the goal cell's centre
    np.testing.assert_array_equal(field.target(near, 0.5), goal)


def test_guide_distance_in_the_goals_cell_is_the_straight_distance():
    scene = load_scene(MINIMAL_NAV_ONLY)
    field = guide.Guide.build(scene)
    goal = np.asarray(scene.goal[:2])
    near = field.centre(field.index(goal))  # a route of length 0 on the grid
    assert not field.in_sight(near, goal)
    off = float(np.hypot(*(near - goal)))
    assert off > 0.0
    assert field.distance(near, near) == (off, off)  # main: (0.0, 0.0)


def test_minimal_nav_only_solves():
    scene = load_scene(MINIMAL_NAV_ONLY)
    result = solve(scene, seed=0)
    assert result.status == "feasible", result.message
    end = np.asarray(result.trajectory[-1])
    assert np.hypot(*(end[:2] - np.asarray(scene.goal[:2]))) <= scene.planner.goal_tolerance
    assert verify(scene, result.trajectory, result.displacements()).feasible


def test_a_turn_that_ends_off_the_goals_position_says_so():
    scene = load_scene(MINIMAL_NAV_ONLY)
    rhp = planning.RecedingHorizonProgram(scene)
    goal = np.asarray(scene.goal, float)
    x = goal + np.array([0.0, 0.025, 0.022])
    loop = planning._Loop(x=x, guess=rhp.stay_guess(x), traj=[x.copy()])
    done = x.copy()
    done[2] = goal[2]
    turn = Turn([done], [np.zeros(3)], True, "final turn in place of -0.022 rad in 1 step(s)")
    planning._record_turn(rhp, loop, turn, 0.0, 1.0)
    assert loop.status == "stalled"
    assert "0.025 m from the goal's position, outside planner.goal_tolerance" in loop.message
    assert "at the goal's position" not in loop.message
