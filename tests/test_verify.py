"""Tests for the independent feasibility check of Definition 1 in ``mdmp_drake.verify``."""

import importlib
import itertools
import json
import math

import numpy as np
import pytest

from mdmp_drake.generate import weave_case
from mdmp_drake.loader import load_scene_string

# The module, not the package's ``mdmp_drake.verify`` function of the same name.
mut = importlib.import_module("mdmp_drake.verify")

# Closed-form distances (disc-disc, disc-box in Drake; polygons in the plane) are exact to a few
# ulps of the ~1 m coordinates; depths compared against an analytic value at a sampled pose.
ATOL_EXACT = 1e-9
# A violation found between knots is reported at the deepest checked pose, which lies within half
# a gap of the truly deepest pose; the depth is 1-Lipschitz in the motion, so it is within
# resolution / 2 of the analytic depth.
ATOL_SAMPLED = mut.DEFAULT_RESOLUTION / 2
# Offset from the feasibility boundary in the property tests: well above PENETRATION_TOL and the
# touching slack of the certificate (resolution / 128), well below the resolution.
BOUNDARY_STEP = 2e-3

DISC_ROBOT = "!Disc {radius: 0.2}"
L_ROBOT = ("!Box {size: [0.6, 0.05], offset: [0.3, 0, 0]}, "
           "!Box {size: [0.05, 0.3], offset: [0, 0.15, 0]}")


def make_scene(obstacles=(), *, robot=DISC_ROBOT, start=(-1.5, 0.0, 0.0), goal=(1.5, 0.0, 0.0),
               workspace=(-2.0, 2.0, -2.0, 2.0), goal_tolerance=0.05, angle_tolerance=0.2):
    """A scene from YAML text; obstacles are YAML flow mappings."""
    lines = [
        "name: test",
        f"robot: {{model: body_velocity, geometry: [{robot}]}}",
        f"start: {list(start)}",
        f"goal: {list(goal)}",
        f"workspace: {list(workspace)}",
        f"planner: {{goal_tolerance: {goal_tolerance}, goal_angle_tolerance: {angle_tolerance}}}",
        "obstacles:" if obstacles else "obstacles: []",
    ]
    lines += [f"  - {o}" for o in obstacles]
    return load_scene_string("\n".join(lines), check_geometry=False)


def straight(start, goal, n=2):
    return np.linspace(start, goal, n)


def only(verification, kind):
    found = [v for v in verification.violations if v.kind == kind]
    assert found, mut.format_violations(verification)
    return found


# ------------------------------------------------------------------------------------------------
# Feasible solutions
# ------------------------------------------------------------------------------------------------


def test_clear_path_is_feasible():
    scene = make_scene(["{name: far, mode: translate, pose: [0, 1.0, 0], "
                        "geometry: [!Disc {radius: 0.3}]}"])
    result = mut.verify(scene, straight(scene.start, scene.goal, 7), {})
    assert result.feasible, mut.format_violations(result)
    assert result.violations == []
    # Nothing comes within the query distance of any segment (the obstacle is 0.5 m off, the
    # walls 1.8 m): one check per state, no sampling in between.
    assert result.checks == 7
    assert math.isinf(result.min_clearance)  # nothing within the query distance
    assert mut.format_violations(result).startswith("feasible")


def test_displacement_that_clears_the_path_is_feasible():
    # A disc right on the path, pushed up until it just clears the robot (1 mm gap).
    scene = make_scene(["{name: blocker, mode: translate, pose: [0, 0, 0], "
                        "geometry: [!Disc {radius: 0.1}]}"])
    path = straight(scene.start, scene.goal)
    assert not mut.verify(scene, path, {}).feasible
    result = mut.verify(scene, path, {"blocker": [0.0, 0.301]})
    assert result.feasible, mut.format_violations(result)
    assert result.min_clearance == pytest.approx(0.001, abs=ATOL_EXACT)


def test_heading_is_compared_modulo_two_pi():
    scene = make_scene(goal=(1.5, 0.0, 0.1))
    path = straight((-1.5, 0.0, 0.0), (1.5, 0.0, 0.1 + 2 * math.pi))
    result = mut.verify(scene, path, {})
    assert result.feasible, mut.format_violations(result)


def test_single_state_path():
    scene = make_scene(start=(0.0, 0.0, 0.0), goal=(0.0, 0.0, 0.0))
    result = mut.verify(scene, [[0.0, 0.0, 0.0]], {})
    assert result.feasible
    assert result.checks == 1


# ------------------------------------------------------------------------------------------------
# Condition 1
# ------------------------------------------------------------------------------------------------


def test_start_off():
    scene = make_scene()
    path = straight((-1.4, 0.0, 0.0), scene.goal)
    result = mut.verify(scene, path, {})
    assert not result.feasible
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (1, "start", [])
    assert v.depth == pytest.approx(0.1, abs=ATOL_EXACT)
    assert v.state == [-1.4, 0.0, 0.0]
    assert v.segment is None


def test_goal_off_position_and_heading():
    scene = make_scene()
    path = straight(scene.start, (1.5, 0.03, 0.5))
    result = mut.verify(scene, path, {})
    (v,) = result.violations  # 3 cm is within the 5 cm tolerance; the heading is not
    assert (v.condition, v.kind) == (1, "goal")
    assert v.depth == pytest.approx(0.5, abs=ATOL_EXACT)
    assert "heading" in v.message
    # A tighter position tolerance makes the position fail too.
    result = mut.verify(scene, path, {}, goal_tolerance=0.01)
    assert sorted(v.depth for v in only(result, "goal")) == pytest.approx([0.03, 0.5])


# ------------------------------------------------------------------------------------------------
# Condition 2
# ------------------------------------------------------------------------------------------------

# Obstacles well away from the robot's path along y = 0.
TWO_DISCS = [
    "{name: a, mode: translate, pose: [-0.5, 1.0, 0], geometry: [!Disc {radius: 0.2}]}",
    "{name: b, mode: translate, pose: [0.5, 1.0, 0], geometry: [!Disc {radius: 0.3}]}",
]


def test_displaced_discs_overlap():
    scene = make_scene(TWO_DISCS)
    path = straight(scene.start, scene.goal)
    # a moves right by 0.6: centres 0.4 apart, radii sum 0.5.
    result = mut.verify(scene, path, {"a": [0.6, 0.0]})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (2, "obstacle_overlap", ["a", "b"])
    assert v.depth == pytest.approx(0.1, abs=ATOL_EXACT)
    # Exactly touching is not an overlap.
    assert mut.verify(scene, path, {"a": [0.5, 0.0]}).feasible


def test_displaced_boxes_overlap_in_the_plane():
    # Box pairs are evaluated in the plane; a rotated overlap with a known depth.
    scene = make_scene([
        "{name: a, mode: translate, pose: [-0.5, 1.0, 0], geometry: [!Box {size: [0.4, 0.4]}]}",
        "{name: b, mode: rotate, pose: [0.5, 1.0, 0], geometry: [!Box {size: [0.4, 0.4]}]}",
    ])
    path = straight(scene.start, scene.goal)
    # b turned by 45 degrees: its corner reaches 0.2 sqrt(2) to the left of its centre.
    d = 1.0 - 0.2 - 0.2 * math.sqrt(2) + 0.01  # a's right face 1 cm past b's corner
    result = mut.verify(scene, path, {"a": [d, 0.0], "b": math.pi / 4})
    (v,) = result.violations
    assert (v.kind, v.obstacles) == ("obstacle_overlap", ["a", "b"])
    assert v.depth == pytest.approx(0.01, abs=ATOL_EXACT)
    assert mut.verify(scene, path, {"a": [d - 0.02, 0.0], "b": [math.pi / 4]}).feasible


def test_rotated_bar_hits_neighbour():
    scene = make_scene([
        "{name: bar, mode: rotate, pose: [0, 1.0, 0], geometry: [!Box {size: [1.0, 0.1]}]}",
        "{name: post, mode: fixed, pose: [0.3, 1.4, 0], geometry: [!Disc {radius: 0.05}]}",
    ])
    path = straight(scene.start, scene.goal)
    assert mut.verify(scene, path, {}).feasible
    result = mut.verify(scene, path, {"bar": 0.9})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (2, "fixed_overlap", ["bar", "post"])


def test_obstacle_overlaps_fixed_geometry():
    scene = make_scene([
        "{name: crate, mode: translate, pose: [0, 1.0, 0], geometry: [!Disc {radius: 0.2}]}",
        "{name: pillar, mode: fixed, pose: [0.6, 1.0, 0], geometry: [!Box {size: [0.2, 0.6]}]}",
    ])
    path = straight(scene.start, scene.goal)
    result = mut.verify(scene, path, {"crate": [0.23, 0.0]})  # disc reaches 0.43, face at 0.5
    assert result.feasible, mut.format_violations(result)
    result = mut.verify(scene, path, {"crate": [0.33, 0.0]})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (2, "fixed_overlap", ["crate", "pillar"])
    assert v.depth == pytest.approx(0.03, abs=ATOL_EXACT)


def test_polygon_overlaps_fixed_polygon():
    scene = make_scene([
        "{name: wedge, mode: translate, pose: [0, 1.0, 0], "
        "geometry: [!Polygon {vertices: [[0, 0], [0.3, 0], [0, 0.3]]}]}",
        "{name: wall, mode: fixed, pose: [0.5, 1.0, 0], "
        "geometry: [!Polygon {vertices: [[0, -0.5], [0.2, -0.5], [0.2, 0.5], [0, 0.5]]}]}",
    ])
    path = straight(scene.start, scene.goal)
    result = mut.verify(scene, path, {"wedge": [0.25, 0.0]})  # tip at 0.55, wall face at 0.5
    (v,) = result.violations
    assert (v.kind, v.obstacles) == ("fixed_overlap", ["wedge", "wall"])
    assert v.depth == pytest.approx(0.05, abs=ATOL_EXACT)


def test_obstacle_pushed_across_the_boundary():
    scene = make_scene(TWO_DISCS)
    path = straight(scene.start, scene.goal)
    result = mut.verify(scene, path, {"b": [0.0, 0.75]})  # top at 1.0 + 0.75 + 0.3 = 2.05
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (2, "workspace", ["b"])
    assert v.depth == pytest.approx(0.05, abs=ATOL_EXACT)


def test_obstacle_pushed_beyond_the_walls():
    # Far past the finite-thickness wall boxes: no contact with them, still outside.
    scene = make_scene(TWO_DISCS)
    path = straight(scene.start, scene.goal)
    result = mut.verify(scene, path, {"a": [0.0, 50.0]})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (2, "workspace", ["a"])
    assert v.depth == pytest.approx(49.2, abs=ATOL_EXACT)  # top of the disc: 51.2 vs 2.0
    assert "origin" in v.message


def test_fixed_obstacle_given_a_displacement():
    scene = make_scene(["{name: rock, mode: fixed, pose: [0, 1.0, 0], "
                        "geometry: [!Disc {radius: 0.2}]}"])
    path = straight(scene.start, scene.goal)
    result = mut.verify(scene, path, {"rock": [0.1, 0.0]})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (2, "fixed_moved", ["rock"])
    # A zero displacement of a fixed obstacle is no violation.
    assert mut.verify(scene, path, {"rock": [0.0, 0.0]}).feasible
    assert mut.verify(scene, path, {"rock": 0.0}).feasible


# ------------------------------------------------------------------------------------------------
# Condition 3
# ------------------------------------------------------------------------------------------------


def test_robot_hits_obstacle_at_a_knot():
    scene = make_scene(["{name: ball, mode: translate, pose: [0.0, 0.35, 0], "
                        "geometry: [!Disc {radius: 0.2}]}"])
    path = np.array([scene.start, [0.0, 0.0, 0.0], scene.goal])
    result = mut.verify(scene, path, {})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles) == (3, "robot_collision", ["ball"])
    assert (v.segment, v.fraction) == (1, 0.0)  # knot x_1 starts segment 1
    assert v.state == [0.0, 0.0, 0.0]
    assert v.depth == pytest.approx(0.05, abs=ATOL_EXACT)
    assert result.min_clearance == pytest.approx(-0.05, abs=ATOL_EXACT)


@pytest.mark.parametrize("shape", [
    "!Box {size: [0.02, 1.0]}",
    "!Polygon {vertices: [[-0.01, -0.5], [0.01, -0.5], [0.01, 0.5], [-0.01, 0.5]]}",
])
def test_segment_cuts_a_thin_wall_between_clear_knots(shape):
    scene = make_scene([f"{{name: sheet, mode: fixed, pose: [0, 0, 0], geometry: [{shape}]}}"],
                       robot="!Disc {radius: 0.1}", start=(-0.2, 0, 0), goal=(0.2, 0, 0))
    for knot in (scene.start, scene.goal):  # both knots 9 cm clear of the sheet
        assert mut.verify(scene, [knot], {}, goal_tolerance=1.0).feasible
    result = mut.verify(scene, [scene.start, scene.goal], {})
    (v,) = result.violations  # one merged violation, not one per sample
    assert (v.condition, v.kind, v.obstacles, v.segment) == (3, "robot_collision", ["sheet"], 0)
    assert v.fraction == pytest.approx(0.5, abs=0.02)
    # Deepest with the disc centred on the sheet: r + half the thickness.
    assert v.depth == pytest.approx(0.11, abs=ATOL_SAMPLED)
    assert "overlapping from" in v.message


@pytest.mark.parametrize("shape,depth", [
    # Disc on the arm's axis at 45 degrees: half the arm width + the radius.
    ("!Disc {radius: 0.03}", 0.025 + 0.03),
    # Square seen diagonally by the arm: half the arm width + half its diagonal.
    ("!Box {size: [0.06, 0.06]}", 0.025 + 0.03 * math.sqrt(2)),
])
def test_rotating_l_robot_sweeps_through_obstacle_mid_segment(shape, depth):
    c = 0.3 / math.sqrt(2)  # on the 45 degree line, 0.3 m from the pivot
    scene = make_scene([f"{{name: peg, mode: fixed, pose: [{c}, {c}, 0], geometry: [{shape}]}}"],
                       robot=L_ROBOT, start=(0, 0, 0), goal=(0, 0, math.pi / 2))
    path = [scene.start, scene.goal]  # turn in place by 90 degrees
    for knot in path:
        assert mut.verify(scene, [knot], {}, goal_angle_tolerance=4.0).feasible
    result = mut.verify(scene, path, {})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles, v.segment) == (3, "robot_collision", ["peg"], 0)
    assert v.fraction == pytest.approx(0.5, abs=0.05)
    assert v.depth == pytest.approx(depth, abs=ATOL_SAMPLED)
    # The same turn with the peg just beyond the arm's reach (0.6 m) is clear.
    c = 0.7 / math.sqrt(2)
    scene = make_scene([f"{{name: peg, mode: fixed, pose: [{c}, {c}, 0], geometry: [{shape}]}}"],
                       robot=L_ROBOT, start=(0, 0, 0), goal=(0, 0, math.pi / 2))
    assert mut.verify(scene, path, {}).feasible


def test_certificate_finds_overlap_between_coarse_samples():
    # At a 0.5 m resolution the samples at x = 0 and x = 0.5 are clear; the graze at x = 0.25 is
    # found by bisecting the uncertified gap.
    scene = make_scene(["{name: pebble, mode: fixed, pose: [0.25, 0.14, 0], "
                        "geometry: [!Disc {radius: 0.05}]}"],
                       robot="!Disc {radius: 0.1}", start=(-1, 0, 0), goal=(1, 0, 0))
    result = mut.verify(scene, [scene.start, scene.goal], {}, resolution=0.5)
    (v,) = result.violations
    assert v.obstacles == ["pebble"]
    assert v.state[0] == pytest.approx(0.25, abs=ATOL_EXACT)
    assert v.depth == pytest.approx(0.01, abs=ATOL_EXACT)


def test_robot_leaves_the_workspace():
    scene = make_scene(goal=(1.5, 0.0, 0.0))
    path = [scene.start, (1.85, 0.0, 0.0), scene.goal]  # disc reaches x = 2.05
    result = mut.verify(scene, path, {})
    (v,) = result.violations
    assert (v.condition, v.kind, v.obstacles, v.segment) == (3, "workspace", [], 1)
    assert v.depth == pytest.approx(0.05, abs=ATOL_EXACT)
    # A state far outside is flagged even though no wall is touched there.
    path = [scene.start, (0.0, 30.0, 0.0), scene.goal]
    result = mut.verify(scene, path, {})
    assert max(v.depth for v in only(result, "workspace")) == pytest.approx(28.2, abs=ATOL_EXACT)


def test_max_violations_caps_the_report():
    posts = [f"{{name: p{i}, mode: fixed, pose: [{-1.0 + 0.5 * i}, 0, 0], "
             "geometry: [!Disc {radius: 0.05}]}" for i in range(5)]
    scene = make_scene(posts)
    path = straight(scene.start, scene.goal)
    result = mut.verify(scene, path, {})
    assert [v.obstacles[0] for v in result.violations] == [f"p{i}" for i in range(5)]
    capped = mut.verify(scene, path, {}, max_violations=2)
    assert [v.obstacles[0] for v in capped.violations] == ["p0", "p1"]
    assert not capped.feasible


# ------------------------------------------------------------------------------------------------
# Property: a disc passing a disc at offset e is feasible iff r + R <= |e|
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("r,big_r", [(0.2, 0.1), (0.05, 0.3)])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("step", [BOUNDARY_STEP, -BOUNDARY_STEP])
def test_disc_passing_disc_boundary(r, big_r, sign, step):
    scene = make_scene(["{name: o, mode: fixed, pose: [0.1, 0, 0], "
                        f"geometry: [!Disc {{radius: {big_r}}}]}}"],
                       robot=f"!Disc {{radius: {r}}}")
    e = sign * (r + big_r + step)
    path = straight((-1.5, e, 0.0), (1.5, e, 0.0), 4)
    result = mut.verify(scene, path, {}, goal_tolerance=1.0)
    assert result.feasible == (r + big_r <= abs(e)), mut.format_violations(result)
    if not result.feasible:
        (v,) = result.violations
        assert v.depth == pytest.approx(-step, abs=ATOL_SAMPLED)


@pytest.mark.parametrize("shape", [
    "!Box {size: [0.3, 0.3]}",
    "!Polygon {vertices: [[-0.15, -0.15], [0.15, -0.15], [0.15, 0.15], [-0.15, 0.15]]}",
])
@pytest.mark.parametrize("step", [1e-4, -1e-4])
def test_disc_sliding_along_a_face_boundary(shape, step):
    # Sliding along a face at 0.1 mm: the certificate must bisect down to it, both for Drake's
    # closed-form disc-box pair and for the in-plane disc-polygon pair.
    scene = make_scene([f"{{name: o, mode: fixed, pose: [0, 0, 0], geometry: [{shape}]}}"],
                       robot="!Disc {radius: 0.1}")
    e = 0.25 + step
    result = mut.verify(scene, straight((-1.5, e, 0.0), (1.5, e, 0.0)), {}, goal_tolerance=1.0)
    assert result.feasible == (step > 0), mut.format_violations(result)
    assert result.min_clearance == pytest.approx(step, abs=ATOL_EXACT)


# ------------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("trajectory", [
    [[-1.5, 0.0, 0.0], [0.0, math.nan, 0.0], [1.5, 0.0, 0.0]],
    [[-1.5, 0.0, 0.0], [math.inf, 0.0, 0.0]],
    [[-1.5, 0.0], [1.5, 0.0]],
    [[-1.5, 0.0, 0.0], [1.5, 0.0]],
    [-1.5, 0.0, 0.0],
    np.zeros((0, 3)),
    "not a path",
    None,
])
def test_bad_trajectory_is_reported_not_raised(trajectory):
    scene = make_scene()
    result = mut.verify(scene, trajectory, {})
    assert not result.feasible
    (v,) = result.violations
    assert (v.kind, v.condition) == ("bad_input", 3)


@pytest.mark.parametrize("displacements,name", [
    ({"nope": [0.1, 0.0]}, "nope"),
    ({"a": [0.1]}, "a"),
    ({"a": [0.1, 0.0, 0.0]}, "a"),
    ({"a": [math.nan, 0.0]}, "a"),
    ({"a": "0.1"}, "a"),
    ({"a": None}, "a"),
    ({"a": [[0.1, 0.0]]}, "a"),
])
def test_bad_displacement_is_reported_not_raised(displacements, name):
    scene = make_scene(TWO_DISCS)
    result = mut.verify(scene, straight(scene.start, scene.goal), displacements)
    assert not result.feasible
    (v,) = result.violations
    assert (v.kind, v.condition, v.obstacles) == ("bad_input", 2, [name])


def test_bad_displacement_does_not_hide_other_violations():
    scene = make_scene(TWO_DISCS)
    result = mut.verify(scene, straight(scene.start, scene.goal),
                        {"nope": 1.0, "a": [0.6, 0.0]})
    assert {v.kind for v in result.violations} == {"bad_input", "obstacle_overlap"}


def test_bad_arguments_raise():
    scene = make_scene()
    path = straight(scene.start, scene.goal)
    with pytest.raises(ValueError, match="resolution"):
        mut.verify(scene, path, {}, resolution=0.0)
    with pytest.raises(ValueError, match="goal_tolerance"):
        mut.verify(scene, path, {}, goal_tolerance=-1.0)
    with pytest.raises(ValueError, match="max_violations"):
        mut.verify(scene, path, {}, max_violations=0)


# ------------------------------------------------------------------------------------------------
# Reporting and speed
# ------------------------------------------------------------------------------------------------


def test_to_dict_and_format():
    scene = make_scene(TWO_DISCS)
    result = mut.verify(scene, straight((-1.4, 0, 0), scene.goal), {"a": [0.6, 0.0]})
    data = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert data["feasible"] is False
    assert [v["kind"] for v in data["violations"]] == ["start", "obstacle_overlap"]
    assert data["min_clearance"] is None
    text = mut.format_violations(result)
    assert text.splitlines()[0].startswith("infeasible: 2 violations")
    assert "'a' and 'b'" in text


def test_exact_planar_distances():
    square = mut._local_piece(load_scene_string(
        "name: s\nrobot: {model: dct, geometry: [!Box {size: [2, 2]}]}", check_geometry=False
    ).robot.geometry[0], ("robot", 0))
    # Corner to corner along the diagonal, a face overlap and a containment.
    assert mut._signed_distance(square, square.placed([3, 3, 0])) == pytest.approx(
        math.sqrt(2), abs=ATOL_EXACT)
    assert mut._signed_distance(square, square.placed([1.7, 0.5, 0])) == pytest.approx(
        -0.3, abs=ATOL_EXACT)
    assert mut._signed_distance(square, square.placed([0, 0, math.pi / 4])) == pytest.approx(
        -(1 + math.sqrt(2)), abs=ATOL_EXACT)


def test_six_meter_path_through_35_obstacles():
    # The verifier's speed on this case is measured by benchmarks/verify_speed.py.
    scene, path, displacements = weave_case(0.151)
    result = mut.verify(scene, path, displacements)
    assert result.feasible, mut.format_violations(result)
    # Dense checks only where something is within reach: near the crests, not along all 6.4 m.
    assert 0 < result.checks < 6.4 / mut.DEFAULT_RESOLUTION
    assert 0.0 < result.min_clearance < 0.002
    # Two millimetres less and the crest under o18 grazes it.
    scene, path, displacements = weave_case(0.149)
    result = mut.verify(scene, path, displacements)
    assert [v.obstacles for v in result.violations] == [["o18"]]


# ------------------------------------------------------------------------------------------------
# Pruning and reuse
# ------------------------------------------------------------------------------------------------


def random_case(rng: np.random.Generator, *, l_robot: bool, n: int = 25):
    """A random scene of mixed shapes and modes (some fixed), a random wandering path and random
    displacements of some obstacles."""
    shapes = ["!Disc {radius: 0.2}", "!Box {size: [0.4, 0.2], offset: [0.1, 0, 0.3]}",
              "!Polygon {vertices: [[-0.2, -0.1], [0.2, -0.1], [0.0, 0.2]]}"]
    modes = ["translate", "rotate", "fixed"]
    obstacles = []
    for i in range(n):
        x, y = rng.uniform(-3.2, 3.2), rng.uniform(-2.2, 2.2)
        obstacles.append(f"{{name: o{i}, mode: {modes[int(rng.integers(3))]}, "
                         f"pose: [{x:.4f}, {y:.4f}, {rng.uniform(-3, 3):.4f}], "
                         f"geometry: [{shapes[int(rng.integers(3))]}]}}")
    knots = np.c_[rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)]
    path = np.vstack([np.linspace(a, b, 8, endpoint=False) for a, b in
                      itertools.pairwise(knots)] + [knots[-1:]])
    scene = make_scene(obstacles, robot=L_ROBOT if l_robot else DISC_ROBOT,
                       start=path[0].tolist(), goal=path[-1].tolist(),
                       workspace=(-3.5, 3.5, -2.5, 2.5))
    disp = {}
    for ob in scene.obstacles:
        if ob.mode != "fixed" and rng.uniform() < 0.4:
            disp[ob.name] = (rng.normal(0, 0.3, 2).tolist() if ob.mode == "translate"
                             else [float(rng.normal(0, 1.0))])
    return scene, path, disp


def summary(v: "mut.Verification") -> tuple:
    return (v.feasible, [(x.kind, x.obstacles, x.segment, round(x.depth, 12))
                         for x in v.violations], v.min_clearance, v.touching_gaps)


@pytest.mark.parametrize("l_robot", [False, True])
def test_pruning_changes_no_verdict(monkeypatch, l_robot):
    # Against the same check with nothing pruned (every obstacle loaded, every segment sampled
    # densely): identical violations, depths, minimum clearance and touching gaps.
    rng = np.random.default_rng(7 if l_robot else 3)
    cases = [random_case(rng, l_robot=l_robot) for _ in range(3)]
    pruned = [mut.verify(scene, path, disp) for scene, path, disp in cases]

    def everything(self, traj, pieces):
        return np.ones(len(pieces), bool), np.ones(max(len(traj) - 1, 1), bool)

    monkeypatch.setattr(mut.Verifier, "within_reach", everything)
    full = [mut.verify(scene, path, disp) for scene, path, disp in cases]
    assert any(not v.feasible for v in full) and any(v.violations for v in full)
    for a, b in zip(pruned, full, strict=True):
        assert summary(a) == summary(b)
        assert a.checks <= b.checks


def test_pruned_obstacles_stay_beyond_reach():
    # The bound itself: every pruned obstacle shape is farther than the query distance from the
    # robot at dense poses along every segment, and so is everything else on a pruned segment.
    rng = np.random.default_rng(11)
    pruned_pieces = pruned_segments = 0
    for _ in range(3):
        scene, path, disp_by_name = random_case(rng, l_robot=True, n=10)
        v = mut.Verifier(scene)
        disp, _ = mut._parse_displacements(scene, disp_by_name)
        pieces = v.placed(disp)
        near_piece, near_seg = v.within_reach(path, pieces)
        pruned_pieces += int((~near_piece).sum())
        pruned_segments += int((~near_seg).sum())
        robot = [mut._local_piece(s, ("robot", 0)) for s in scene.robot.geometry]
        for k in range(len(path) - 1):
            for f in np.linspace(0.0, 1.0, 11):
                pose = path[k] + f * (path[k + 1] - path[k])
                placed = [r.placed(pose) for r in robot]
                for p, near in zip(pieces, near_piece, strict=True):
                    if near and near_seg[k]:
                        continue
                    d = min(mut._signed_distance(r, p) for r in placed)
                    assert d > v.reach, (k, f, p.key, d)
                if not near_seg[k]:
                    assert mut._workspace_clearance(placed, scene.workspace) > v.reach
    assert pruned_pieces > 0 and pruned_segments > 0


@pytest.mark.parametrize(("queries", "worlds"), [("plane", 0), ("scenegraph", 1)])
def test_one_verifier_reuses_its_world(queries, worlds):
    scene, path, good = weave_case(0.151)
    bad = weave_case(0.149)[2]
    checker = mut.Verifier(scene, queries=queries)
    for disp in (good, bad, {"o18": [0.0, 0.01]}, {}):
        assert summary(checker.verify(path, disp)) == summary(mut.verify(scene, path, disp))
    assert checker.worlds_built == worlds


# ------------------------------------------------------------------------------------------------
# The batched path check against the SceneGraph reference
# ------------------------------------------------------------------------------------------------

NEAR_SHAPES = ["!Disc {radius: 0.15}", "!Box {size: [0.3, 0.12], offset: [0.05, 0, 0.4]}",
               "!Polygon {vertices: [[-0.15, -0.1], [0.15, -0.1], [0.0, 0.15]]}"]
# Clearances the obstacles are placed at, each at one pose of the path (m): a few millimetres
# either side of contact, where the certificate bisects and violations are shallow.
NEAR_CONTACT = 3e-3


def robot_clearance(robot, pose, piece) -> float:
    return min(mut._signed_distance(r.placed(pose), piece) for r in robot)


def near_contact_case(rng: np.random.Generator, *, l_robot: bool, n: int = 12,
                      clear: bool = False):
    """A path wandering from left to right, and obstacles each placed (by bisection from a
    random pose of the path, off to one side) at a clearance within NEAR_CONTACT of zero from
    the robot at that pose (every third touching it; only positive clearances otherwise when
    ``clear``, and then the obstacles the path hits elsewhere dropped); some of them displaced
    by a millimetre or two (any mode), some fixed."""
    knots = np.c_[np.linspace(-2.4, 2.4, 5) + rng.uniform(-0.3, 0.3, 5),
                  rng.uniform(-1.4, 1.4, 5), rng.uniform(-1, 1, 5)]
    path = np.vstack([np.linspace(a, b, 6, endpoint=False) for a, b in
                      itertools.pairwise(knots)] + [knots[-1:]])
    robot_text = L_ROBOT if l_robot else DISC_ROBOT
    robot = [mut._local_piece(s, ("robot", 0)) for s in make_scene(robot=robot_text).robot.geometry]
    obstacles, disp = [], {}
    for i in range(n):
        k, f = int(rng.integers(len(path) - 1)), rng.uniform()
        pose = path[k] + f * (path[k + 1] - path[k])
        text = NEAR_SHAPES[int(rng.integers(len(NEAR_SHAPES)))]
        heading = float(rng.uniform(-3, 3))
        shape = load_scene_string(f"name: s\nrobot: {{model: dct, geometry: [{text}]}}",
                                  check_geometry=False).robot.geometry[0]
        local = mut._local_piece(shape, ("obstacle", i))
        # Off to one side of the path, so that the robot passes it rather than runs into it.
        step = path[k + 1, :2] - path[k, :2]
        side = math.atan2(step[1], step[0]) + rng.choice([-1, 1]) * math.pi / 2
        u = np.array([math.cos(side), math.sin(side)])
        target = 0.0 if i % 3 == 0 else rng.uniform(0.1 * NEAR_CONTACT if clear else
                                                    -NEAR_CONTACT, NEAR_CONTACT)
        lo, hi = 0.0, 2.0  # overlapping at the pose itself, far at 2 m
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            at = [pose[0] + mid * u[0], pose[1] + mid * u[1], heading]
            lo, hi = (mid, hi) if robot_clearance(robot, pose, local.placed(at)) < target else \
                (lo, mid)
        x, y = float(pose[0] + hi * u[0]), float(pose[1] + hi * u[1])
        mode = ["translate", "rotate", "planar", "fixed"][int(rng.integers(4))]
        obstacles.append(f"{{name: o{i}, mode: {mode}, pose: [{x!r}, {y!r}, {heading!r}], "
                         f"geometry: [{text}]}}")
        if mode != "fixed" and rng.uniform() < 0.3:
            disp[f"o{i}"] = {"translate": rng.normal(0, 1e-3, 2).tolist(),
                             "rotate": [float(rng.normal(0, 2e-3))],
                             "planar": rng.normal(0, [1e-3, 1e-3, 2e-3]).tolist()}[mode]
    while True:
        scene = make_scene(obstacles, robot=robot_text, start=path[0].tolist(),
                           goal=path[-1].tolist(), workspace=(-3.4, 3.4, -2.1, 2.1))
        # Clear: drop the obstacles the path (elsewhere) or another obstacle runs into, as the
        # reference sees it.
        named = {n for v in mut.Verifier(scene, queries="scenegraph").verify(path, disp).violations
                 for n in v.obstacles} if clear else set()
        if not named:
            return scene, path, disp
        obstacles = [o for o, ob in zip(obstacles, scene.obstacles, strict=True)
                     if ob.name not in named]
        disp = {k: v for k, v in disp.items() if k not in named}


def reported(v: "mut.Verification") -> list[tuple]:
    """The path violations in path order (ties at one pose by kind and owner)."""
    return sorted((x.segment, x.fraction, x.kind, x.obstacles, x.depth, x.state)
                  for x in v.violations if x.condition == 3)


@pytest.mark.parametrize("l_robot", [False, True])
def test_plane_queries_agree_with_the_scenegraph_reference_near_contact(l_robot):
    # Both compute exact distances (closed forms in Drake, the plane for polygons; the plane for
    # everything in the batch), so they may differ only by rounding (ATOL_EXACT): the same
    # verdict, the same violations at the same poses with the same depths, the same minimum
    # clearance and touching gaps.
    rng = np.random.default_rng(21 if l_robot else 20)
    seen = {"feasible": 0, "infeasible": 0, "touching": 0}
    for case in range(6):
        scene, path, disp = near_contact_case(rng, l_robot=l_robot, clear=case % 2 == 1)
        plane = mut.Verifier(scene).verify(path, disp)
        ref = mut.Verifier(scene, queries="scenegraph").verify(path, disp)
        assert plane.feasible == ref.feasible, mut.format_violations(ref)
        assert [x.kind for x in plane.violations if x.condition != 3] == \
            [x.kind for x in ref.violations if x.condition != 3]
        a, b = reported(plane), reported(ref)
        assert [x[:1] + x[2:4] for x in a] == [x[:1] + x[2:4] for x in b]
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose([x[1], x[4], *x[5]], [y[1], y[4], *y[5]], rtol=0,
                                       atol=ATOL_EXACT, err_msg=str(y))
        assert plane.min_clearance == pytest.approx(ref.min_clearance, abs=ATOL_EXACT)
        assert plane.touching_gaps == ref.touching_gaps
        # A far segment with something at an end is sampled densely; the reference checks
        # that end pose twice.
        assert plane.checks <= ref.checks
        seen["feasible" if ref.feasible else "infeasible"] += 1
        seen["touching"] += ref.touching_gaps
    # A disc robot's gaps near contact are closed by the exact swept certificate (its capsule),
    # so only the L-shaped robot's leave gaps to count as touching.
    assert seen["feasible"] and seen["infeasible"] and (seen["touching"] or not l_robot), seen


def test_small_batches_change_nothing(monkeypatch):
    # Blocks of 7 poses: runs of violations, gaps and their bisection straddle block
    # boundaries everywhere.
    rng = np.random.default_rng(5)
    cases = [near_contact_case(rng, l_robot=True) for _ in range(3)]
    cases.append(weave_case(0.149))
    whole = [mut.verify(scene, path, disp) for scene, path, disp in cases]
    monkeypatch.setattr(mut, "BATCH_POSES", 7)
    for (scene, path, disp), v in zip(cases, whole, strict=True):
        assert summary(mut.verify(scene, path, disp)) == summary(v)
    assert any(v.violations for v in whole)


def test_a_capped_walk_stops_early_and_reports_whole_runs(monkeypatch):
    posts = [f"{{name: p{i}, mode: fixed, pose: [{-1.0 + 0.5 * i}, 0, 0], "
             "geometry: [!Disc {radius: 0.05}]}" for i in range(5)]
    scene = make_scene(posts)
    path = straight(scene.start, scene.goal)
    monkeypatch.setattr(mut, "BATCH_POSES", 16)
    full = mut.verify(scene, path, {})
    capped = mut.verify(scene, path, {}, max_violations=2)
    assert [v.to_dict() for v in capped.violations] == \
        [v.to_dict() for v in full.violations[:2]]
    assert capped.checks < full.checks / 2


def test_unknown_queries_are_refused():
    with pytest.raises(ValueError, match="queries must be one of"):
        mut.Verifier(make_scene(), queries="fcl")


# ------------------------------------------------------------------------------------------------
# Kept verdicts
# ------------------------------------------------------------------------------------------------


def test_the_same_solution_is_verified_once():
    scene, path, good = weave_case(0.151)
    bad = weave_case(0.149)[2]
    checker = mut.Verifier(scene)
    first = checker.verify(path, good)
    first.violations.append("changed by the caller")  # a copy: the kept verdict is untouched
    again = checker.verify(np.array(path), dict(good))
    assert checker.reused == 1
    assert summary(again) == summary(mut.verify(scene, path, good)) and again.feasible
    # A zero displacement is no displacement.
    assert summary(checker.verify(path, {**good, "o0": [0.0, 0.0]})) == summary(again)
    assert checker.reused == 2
    # Anything else is checked afresh: other displacements, another path, other settings.
    assert not checker.verify(path, bad).feasible
    assert checker.verify(path[::-1], good).violations
    checker.verify(path, bad, max_violations=1)
    checker.verify(path, good, goal_tolerance=1.0)
    assert checker.reused == 2
