"""Refinement phase and the whole solve on cases with a known optimum."""

import dataclasses as dc
import math

import numpy as np
import pytest

import mdmp_drake.refinement as mut
from mdmp_drake import pipeline, scenes
from mdmp_drake.joint import JointResult
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.planning import plan
from mdmp_drake.result import Result
from mdmp_drake.verify import verify

#: The polish stops at a clearance of OBSTACLE_MARGIN (2e-4 m) from the path and SNOPT's
#: optimality tolerance 1e-5 moves the optimum by far less; 1e-3 m bounds both with room.
POLISH_ATOL = 1e-3
#: The sampling refinement moves in increments of Delta = 0.01 from y; it may end up to one
#: increment (plus the margin) beyond the optimum.
SAMPLING_SLACK = 0.01 + 1e-3
#: Bisection resolution of the independent smallest-clearing-angle search, in radians.
ANGLE_RESOLUTION = 1e-4
#: Coarse scan step of that search (feasible angle ranges are much wider than this), radians.
ANGLE_SCAN = 0.02


def _straight(scene):
    """The same scene with the dct robot forced straight ahead (C = T = 0, D >= 0)."""
    robot = dc.replace(scene.robot, limits=dc.replace(
        scene.robot.limits, lower=[0.0, 0.0, 0.0], upper=[0.1, 0.0, 0.0]))
    return dc.replace(scene, robot=robot)


@pytest.fixture
def disc_scene(make_scene):
    """The dct robot (radius r) forced straight along y = 0 past a disc (radius R) at y = e."""

    def build(e: float, r: float = 0.2, R: float = 0.3):
        return make_scene(f"[!Disc {{radius: {r}}}]",
                          f"  - {{name: o, pose: [0, {e}, 0], geometry: [!Disc {{radius: {R}}}]}}",
                          name="pass_one_disc",
                          limits="limits: {lower: [0, 0, 0], upper: [0.1, 0, 0]}",
                          workspace="[-2, 2, -1.5, 1.5]", check_geometry=True)

    return build


@pytest.mark.parametrize("e", [0.1, -0.25])
def test_straight_past_one_disc_moves_it_r_plus_R_minus_offset(e, disc_scene):
    r, R = 0.2, 0.3
    result = solve(disc_scene(e, r, R))
    assert result.status == "feasible", result.message
    expected = r + R - abs(e)
    np.testing.assert_allclose(result.sum_d, expected, atol=POLISH_ATOL)
    assert expected - POLISH_ATOL <= result.sum_d_sampling <= expected + SAMPLING_SLACK
    dx, dy = result.obstacles[0].displacement
    assert abs(dx) < POLISH_ATOL and np.sign(dy) == np.sign(e), "pushed straight away"


def test_two_side_by_side_gets_the_enumerated_optimum():
    # The robot is forced along y = 0, between the bins. Enumerate the sides each bin can go:
    # a bin cannot cross the path, so each goes away from it, by (r + R) - |y_i|, which must
    # fit between the path and its wall.
    scene = _straight(scenes.load("two_side_by_side"))
    r = scene.robot.geometry[0].radius
    options = []
    ymin, ymax = scene.workspace[2], scene.workspace[3]
    for signs in ((-1, 1), (1, -1), (1, 1), (-1, -1)):
        total = 0.0
        ok = True
        for ob, sgn in zip(scene.obstacles, signs, strict=True):
            R = ob.geometry[0].radius
            y = ob.pose[1]
            target = sgn * (r + R)  # the bin's centre just clear of the path, on side sgn
            if sgn * y >= r + R:
                continue
            if not (ymin + R <= target <= ymax - R):
                ok = False
            total += abs(target - y)
        if ok:
            options.append(total)
    best = min(options)
    result = solve(scene)
    assert result.status == "feasible", result.message
    np.testing.assert_allclose(result.sum_d, best, atol=2 * POLISH_ATOL)
    south, north = result.obstacles
    assert south.displacement[1] < 0 < north.displacement[1]


def _smallest_clearing_angle(scene, trajectory) -> float:
    """Independent search: the smallest |angle| (either sign) that the verifier accepts."""
    name = scene.obstacles[0].name
    best = math.inf
    for sign in (1.0, -1.0):
        # The feasible angles need not be an interval reaching pi/2 (a bar turned too far can
        # block the path again): scan coarsely for the first feasible angle, then bisect.
        grid = np.arange(1, int(math.pi / 2 / ANGLE_SCAN) + 1) * ANGLE_SCAN
        hits = next((a for a in grid
                     if verify(scene, trajectory, {name: [sign * a]}).feasible), None)
        if hits is None:
            continue
        lo, hi = hits - ANGLE_SCAN, hits
        while hi - lo > ANGLE_RESOLUTION:
            mid = (lo + hi) / 2
            if verify(scene, trajectory, {name: [sign * mid]}).feasible:
                hi = mid
            else:
                lo = mid
        best = min(best, hi)
    return best


def test_rotate_bar_gets_the_smallest_clearing_angle():
    # The refinement (sampling + polish) on the planning phase's path; the joint polish moves
    # the path too, so it is judged by the verifier and sum d alone (see below).
    scene = scenes.load("rotate_bar")
    result = solve(scene, joint=False)
    assert result.status == "feasible", result.message
    angle = abs(result.obstacles[0].displacement[0])
    smallest = _smallest_clearing_angle(scene, np.asarray(result.trajectory))
    assert smallest < math.inf
    # The polish keeps OBSTACLE_MARGIN of clearance: at the bar's end (0.45 m from the pivot)
    # that is 2e-4 / 0.45 rad more than touching.
    assert smallest - ANGLE_RESOLUTION <= angle <= smallest + 2e-3, (angle, smallest)


def test_sampling_is_seeded_and_deterministic():
    scene = scenes.load("two_side_by_side")
    p = plan(scene)
    outs = []
    for _ in range(2):
        prog = mut.RefinementProgram(scene, p.trajectory)
        r = mut.sample_displacement(prog, p.overlaps, delta=0.01, samples=16,
                                    max_increments=200, seed=7)
        outs.append({i: d.tolist() for i, d in r.displacements.items()})
    assert outs[0] == outs[1]


def test_refinement_failure_names_the_obstacles_left():
    # The only obstacle sits in a corridor exactly as wide as it: it cannot leave the path.
    scene = load_scene_string("""
name: jammed
robot:
  model: dct
  geometry: [!Disc {radius: 0.2}]
  limits: {lower: [0, 0, 0], upper: [0.1, 0, 0]}
start: [-1.5, 0, 0]
goal: [1.5, 0, 0]
workspace: [-2, 2, -0.31, 0.31]
obstacles:
  - {name: jam, pose: [0, 0, 0], geometry: [!Disc {radius: 0.3}]}
refinement: {max_increments: 30}
""")
    result = solve(scene)
    assert result.status in ("infeasible", "failed")
    assert not result.feasible
    assert "jam" in result.message


def test_result_round_trips_through_json(tmp_path, disc_scene):
    result = solve(disc_scene(0.1))
    path = result.save(tmp_path / "result.json")
    again = Result.load(path)
    assert again.to_dict() == result.to_dict()
    check = verify(disc_scene(0.1), again.trajectory, again.displacements())
    assert check.feasible


def test_every_bundled_teaching_scene_solves_to_a_verified_plan():
    for name in ("one_obstacle", "doorway", "two_side_by_side", "rotate_bar"):
        scene = scenes.load(name)
        result = solve(scene)
        assert result.status == "feasible", (name, result.message)
        assert verify(scene, result.trajectory, result.displacements()).feasible, name
        assert result.sum_d <= result.sum_d_sampling + 1e-12, name


def test_joint_polish_is_kept_when_verified_and_better():
    # On rotate_bar the joint polish moves the path around the bar's end and turns the bar by
    # less than the fixed-path polish can (0.65 rad against 1.02 rad).
    scene = scenes.load("rotate_bar")
    result = solve(scene)
    assert result.status == "feasible", result.message
    joint = result.refinement.joint
    assert joint is not None and joint.success, result.refinement
    assert joint.kept is True, result.message
    assert joint.sum_d < result.sum_d_polish
    # after it, the polish on the joint path may only lower sum d further
    after = result.refinement.path_polish
    assert result.sum_d == (after.sum_d if after and after.kept else joint.sum_d)
    assert result.sum_d <= joint.sum_d
    assert verify(scene, result.trajectory, result.displacements()).feasible


@pytest.mark.parametrize("change, why", [
    # The polish's own rotation again: verified (the polish's result was), but no decrease.
    (1.0, "no decrease"),
    # No rotation at all: a lower sum d, but the path runs through the bar.
    (0.0, "verifier rejected it"),
])
def test_joint_polish_is_not_kept_when_rejected_or_worse(monkeypatch, change, why):
    scene = scenes.load("rotate_bar")

    def fake_joint(scene, system, trajectory, controls, displacements, **kwargs):
        return JointResult(True, "fake", np.asarray(trajectory), np.asarray(controls),
                           {n: change * np.asarray(d) for n, d in displacements.items()},
                           "fake", 0.0)

    monkeypatch.setattr(pipeline, "joint_polish", fake_joint)
    result = solve(scene)
    joint = result.refinement.joint
    assert joint.kept is False
    assert f"joint polish not kept ({why})" in result.message
    np.testing.assert_allclose(joint.sum_d, change * result.sum_d_polish, rtol=1e-12)
    assert result.sum_d == result.sum_d_polish
    assert result.status == "feasible", result.message


def test_polish_from_blocks_turned_flat_finds_the_small_turns():
    # rotation_exact's blocks turned flat (by pi/2) clear a path near the band's upper edge, but
    # no pair is near at that start: the way back upright crosses the path 0.4 m off, and a
    # first solve over the near pairs alone turns them into it. The pairs of each block's way
    # back then keep it clear, and it stops at the small turns that let the path by.
    scene = scenes.load("rotation_exact")
    X = np.zeros((341, 3))
    X[:, 0], X[:, 1] = np.linspace(-1.7, 1.7, 341), 0.4
    flat = {"block_west": [-math.pi / 2], "block_east": [math.pi / 2]}
    assert verify(scene, X, flat).feasible
    r = mut.polish(mut.RefinementProgram(scene, X), flat)
    assert r.success, r.message
    assert verify(scene, X, r.displacements).feasible
    assert all(0.3 < abs(float(d[0])) < 1.0 for d in r.displacements.values())


def test_way_back_bounds_every_point_of_the_obstacle():
    ob = scenes.load("rotation_exact").obstacles[0]
    R = mut.geometry_extent(ob.geometry)
    assert mut.way_back(ob, [math.pi / 2]) == pytest.approx(2 * R * math.sin(math.pi / 4))
    assert mut.way_back(ob, [3 * math.pi]) == pytest.approx(2 * R)  # a turn past pi: the diameter
    mover = dc.replace(ob, mode="planar")
    assert mut.way_back(mover, [0.3, 0.4, 0.0]) == pytest.approx(0.5)
