"""The verifier's numerics and scale: degenerate polygons, tiny scenes, scenes built in Python,
and bounded work on grazing paths.

Each class is tested at its root: a polygon edge too short for a normal is refused at load (and
by the verifier for a scene built in Python), a NaN distance is a collision, the touching
tolerances follow the scene's smallest feature, every scene is validated before ``verify`` and
``solve`` use it, and the path check stops at a stated limit of poses with a violation.
"""

import dataclasses as dc
import importlib
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from mdmp_drake import cli, scenes
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.result import Result
from mdmp_drake.scene import (
    GOAL_TOLERANCE,
    MIN_EDGE_RTOL,
    REFERENCE_SCALE,
    Box,
    Disc,
    Obstacle,
    Planner,
    Polygon,
    Robot,
    Scene,
    SceneError,
    polygon_defect,
)

mut = importlib.import_module("mdmp_drake.verify")  # the package's ``verify`` is the function

#: The offset (m) of the extra vertex beside a corner: its edge squares to 0 in doubles.
TINY = 1e-170
#: A 0.2 m square with one extra vertex TINY from its corner at the shape frame's origin (a
#: corner at 0, so that the vertex stays distinct), and the offset that centres it.
DEGENERATE_SQUARE = [[0.0, 0.0], [TINY, 0.0], [0.2, 0.0], [0.2, 0.2], [0.0, 0.2]]
CENTRED = [-0.1, -0.1, 0.0]
#: The same square without it, centred.
SQUARE = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]


def _scene(obstacles, robot_shapes=None, *, start=(-1.0, 0.0, 0.0), goal=(1.0, 0.0, 0.0),
           workspace=(-1.5, 1.5, -0.5, 0.5), planner=None) -> Scene:
    return Scene(name="numerics",
                 robot=Robot(model="point", geometry=robot_shapes or [Disc(radius=0.05)]),
                 start=list(start), goal=list(goal), workspace=list(workspace),
                 obstacles=obstacles, weights=dc.replace(Scene().weights, M_u=[1.0, 1.0]),
                 planner=planner or Planner())


def _straight(a, b, n=50) -> np.ndarray:
    return np.linspace(a, b, n)


def _through_the_middle(scene: Scene) -> np.ndarray:
    return _straight(scene.start, scene.goal)


# ------------------------------------------------------------------------------------------------
# 1. The invisible polygon
# ------------------------------------------------------------------------------------------------

DEGENERATE_CASES = {
    "fixed_wall": lambda: _scene([Obstacle(name="wall", mode="fixed", geometry=[
        Polygon(vertices=DEGENERATE_SQUARE, offset=CENTRED)])]),
    "robot": lambda: _scene([Obstacle(name="wall", mode="fixed",
                                      geometry=[Polygon(vertices=SQUARE)])],
                            [Polygon(vertices=[[x / 2, y / 2] for x, y in DEGENERATE_SQUARE],
                                     offset=[-0.05, -0.05, 0.0])]),
    "unmoved_crate": lambda: _scene([Obstacle(name="crate", mode="translate", geometry=[
        Polygon(vertices=DEGENERATE_SQUARE, offset=CENTRED)])]),
}
#: The field each case names.
DEGENERATE_FIELDS = {"fixed_wall": "obstacles[0].geometry[0].vertices",
                     "robot": "robot.geometry[0].vertices",
                     "unmoved_crate": "obstacles[0].geometry[0].vertices"}


def test_an_edge_shorter_than_a_normal_allows_is_refused():
    assert "edge from vertex 0 to vertex 1" in polygon_defect(DEGENERATE_SQUARE)
    # An edge just above the relative limit is a valid (nearly straight) polygon.
    ok = [[0.0, 0.0], [0.2 * MIN_EDGE_RTOL * 2, 0.0], [0.2, 0.0], [0.2, 0.2], [0.0, 0.2]]
    assert polygon_defect(ok) is None
    assert polygon_defect(SQUARE) is None


def test_a_polygon_thinner_than_the_smallest_shape_is_refused():
    sliver = [[0.0, 0.0], [1e-7, 0.0], [1e-7, 1e-7], [0.0, 1e-7]]  # 0.1 um square
    assert "wide at its narrowest" in polygon_defect(sliver)


@pytest.mark.parametrize("case", list(DEGENERATE_CASES))
def test_degenerate_polygon_through_mdmp_verify_is_not_feasible(case, tmp_path, capsys):
    """The robot drives straight through the shape; ``mdmp verify`` must not exit 0."""
    scene = DEGENERATE_CASES[case]()
    scene_path = tmp_path / "scene.yaml"
    scene_path.write_text(scene.to_yaml())
    result = Result(trajectory=_through_the_middle(scene).tolist(),
                    scene={"name": scene.name, "hash": scene.content_hash()})
    result_path = tmp_path / "result.json"
    result.save(result_path)
    rc = cli.main(["verify", str(scene_path), str(result_path)])
    _, err = capsys.readouterr()
    assert rc == cli.EXIT_BAD_INPUT
    assert DEGENERATE_FIELDS[case] in err and "edge from vertex 0" in err


@pytest.mark.parametrize("case", list(DEGENERATE_CASES))
def test_degenerate_polygon_built_in_python_is_refused_by_verify(case):
    scene = DEGENERATE_CASES[case]()
    check = mut.verify(scene, _through_the_middle(scene), {})
    assert not check.feasible
    assert [v.kind for v in check.violations] == [mut.BAD_INPUT]
    assert DEGENERATE_FIELDS[case] in check.violations[0].message


def test_a_nan_distance_is_a_collision_not_out_of_reach():
    """Beneath the validation: a polygon whose normals are NaN is within reach and collides."""
    scene = _scene([Obstacle(name="wall", mode="fixed", geometry=[Polygon(vertices=SQUARE)])])
    wall = mut._local_piece(Polygon(vertices=SQUARE), (mut.FIXED, 0))
    wall.normals = np.full_like(wall.normals, np.nan)
    robot = [mut._local_piece(s, (mut.ROBOT, 0)) for s in scene.robot.geometry]
    clear = mut._Clearances(scene, robot, [wall], mut.DEFAULT_RESOLUTION,
                            mut.PENETRATION_TOL)
    out = clear(np.array([[-0.15, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    assert np.all(out[:, 0] == -math.inf)
    problems = mut._nonfinite_pieces(scene, robot, [[wall]])
    assert [v.kind for v in problems] == [mut.BAD_INPUT]


# ------------------------------------------------------------------------------------------------
# 2. Scale
# ------------------------------------------------------------------------------------------------

#: A robot 10 um across (radius 5 um) and a fixed wall 20 um thick across its way.
MICRO_RADIUS = 5e-6
MICRO_WALL = 2e-5
#: Where the robot just touches the wall on either side, plus a hair (m).
MICRO_STANDOFF = MICRO_RADIUS + MICRO_WALL / 2 + 5e-7
#: The robot's speed limit (m/s): a step of 14 um, in proportion to its size (its scale sets
#: the default goal tolerance, ``scene.default_goal_tolerance``).
MICRO_SPEED = 1e-4


def _micro_scene(**planner) -> Scene:
    text = f"""
name: micro
robot: {{model: point, geometry: [!Disc {{radius: {MICRO_RADIUS}}}],
        limits: {{lower: [{-MICRO_SPEED}, {-MICRO_SPEED}], upper: [{MICRO_SPEED}, {MICRO_SPEED}]}}}}
start: [{-MICRO_STANDOFF}, 0.0, 0.0]
goal: [{MICRO_STANDOFF}, 0.0, 0.0]
workspace: [-1.0e-3, 1.0e-3, -1.0e-3, 1.0e-3]
obstacles:
  - {{name: wall, mode: fixed, geometry: [!Box {{size: [{MICRO_WALL}, 1.0e-3]}}]}}
"""
    if planner:
        text += "planner: {" + ", ".join(f"{k}: {v}" for k, v in planner.items()) + "}\n"
    return load_scene_string(text)


def test_a_10_um_robot_does_not_jump_through_a_20_um_wall():
    """One segment from touching on one side to touching on the other: its motion (31 um)
    was below the old absolute touching gap (78 um), so the jump counted as touching."""
    scene = _micro_scene()
    check = mut.verify(scene, [scene.start, scene.goal], {})
    assert not check.feasible
    assert [v.kind for v in check.violations] == [mut.ROBOT_COLLISION]
    assert check.violations[0].depth > MICRO_RADIUS  # the depth at the wall's middle
    touch, min_gap = mut.Verifier(scene).tolerances
    assert touch <= mut.FEATURE_TOUCH * MICRO_RADIUS
    assert min_gap <= mut.FEATURE_GAP * MICRO_RADIUS / mut.MIN_GAP_DIVISOR


def test_a_small_robot_has_a_small_default_goal_tolerance():
    """A scene file that names no goal tolerance gets one in proportion to the robot's scale
    (the larger of its size and its step: here the step, MICRO_SPEED x 0.1 s x sqrt 2)."""
    scene = _micro_scene()
    assert scene.planner.goal_tolerance == pytest.approx(
        GOAL_TOLERANCE * MICRO_SPEED * 0.1 * math.sqrt(2) / REFERENCE_SCALE)
    # Standing still at the start is not reaching a goal 31 um away.
    check = mut.verify(scene, [scene.start], {})
    assert [v.kind for v in check.violations] == [mut.GOAL]
    # A tolerance the file gives is kept.
    assert _micro_scene(goal_tolerance=0.05).planner.goal_tolerance == 0.05


@pytest.mark.parametrize("name", scenes.names())
def test_bundled_scenes_keep_the_absolute_tolerances(name):
    """Every relative length reduces to today's absolute one on the bundled scenes."""
    scene = scenes.load(name)
    assert mut.Verifier(scene).tolerances == (mut.PENETRATION_TOL,
                                              mut.DEFAULT_RESOLUTION / mut.MIN_GAP_DIVISOR)
    if "goal_tolerance" not in scenes.path(name).read_text():
        assert scene.planner.goal_tolerance == GOAL_TOLERANCE


# ------------------------------------------------------------------------------------------------
# 3. Scenes built in Python
# ------------------------------------------------------------------------------------------------


def _nan_box_scene() -> Scene:
    return _scene([Obstacle(name="crate", mode="translate",
                            geometry=[Box(size=[math.nan, 0.2])])])


def test_nan_box_size_built_in_python_is_refused_by_verify():
    scene = _nan_box_scene()
    check = mut.verify(scene, _through_the_middle(scene), {})
    assert not check.feasible
    assert [v.kind for v in check.violations] == [mut.BAD_INPUT]
    assert "obstacles[0].geometry[0].size[0]" in check.violations[0].message


def test_nan_box_size_built_in_python_is_refused_by_solve():
    with pytest.raises(SceneError) as e:
        solve(_nan_box_scene())
    assert e.value.field == "obstacles[0].geometry[0].size[0]"


def test_nan_robot_radius_and_pose_are_refused_by_verify():
    scene = _scene([Obstacle(name="crate", pose=[0.0, math.nan, 0.0],
                             geometry=[Disc(radius=0.1)])])
    check = mut.verify(scene, _through_the_middle(scene), {})
    assert "obstacles[0].pose[1]" in check.violations[0].message
    scene = _scene([], [Disc(radius=math.nan)])
    check = mut.verify(scene, _through_the_middle(scene), {})
    assert "robot.geometry[0].radius" in check.violations[0].message
    assert check.violations[0].condition == 3


@pytest.mark.parametrize("shape, field", [
    (lambda: Disc(radius=None), "obstacles[0].geometry[0].radius"),
    (lambda: Disc(radius="0.1"), "obstacles[0].geometry[0].radius"),
    (lambda: Disc(radius=[0.1]), "obstacles[0].geometry[0].radius"),
    (lambda: Box(size=None), "obstacles[0].geometry[0].size"),
    (lambda: Box(size=["0.1", "0.2"]), "obstacles[0].geometry[0].size[0]"),
    (lambda: Box(size=0.2), "obstacles[0].geometry[0].size"),
    (lambda: Polygon(vertices=[0.0, 0.0, 0.1, 0.0, 0.0, 0.1]),
     "obstacles[0].geometry[0].vertices[0]"),
    (lambda: Polygon(vertices=[["0", "0"], ["1", "0"], ["0", "1"]]),
     "obstacles[0].geometry[0].vertices[0][0]"),
    (lambda: Disc(radius=0.1, offset=0.0), "obstacles[0].geometry[0].offset"),
    (lambda: "disc", "obstacles[0].geometry[0]"),
])
def test_a_python_scene_with_a_value_of_the_wrong_type_is_refused_naming_it(shape, field):
    scene = _scene([Obstacle(name="crate", geometry=[shape()])])
    check = mut.verify(scene, _through_the_middle(scene), {})  # never a traceback
    assert [v.kind for v in check.violations] == [mut.BAD_INPUT]
    assert check.violations[0].message.startswith(f"scene: {field}: ")
    with pytest.raises(SceneError) as e:
        solve(scene)
    assert e.value.field == field


@pytest.mark.parametrize("change, field", [
    ({"start": None}, "start"),
    ({"workspace": ("-2", "2", "-1", "1")}, "workspace[0]"),
    ({"obstacles": None}, "obstacles"),
    ({"obstacles": [{"name": "crate"}]}, "obstacles[0]"),
])
def test_a_python_scene_with_a_field_of_the_wrong_type_is_refused_naming_it(change, field):
    scene = dc.replace(_scene([]), **change)
    check = mut.verify(scene, [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], {})
    assert [v.kind for v in check.violations] == [mut.BAD_INPUT]
    assert check.violations[0].message.startswith(f"scene: {field}: ")
    with pytest.raises(SceneError) as e:
        solve(scene)
    assert e.value.field == field


def test_numpy_sizes_and_tuple_offsets_are_read_as_lists():
    crate = Obstacle(name="crate", geometry=[Box(size=np.array([0.2, 0.2]),
                                                 offset=(0.0, 0.0, 0.0))])
    scene = _scene([crate])
    check = mut.verify(scene, _through_the_middle(scene), {})
    assert [v.kind for v in check.violations] == [mut.ROBOT_COLLISION]


def test_a_scene_changed_after_the_verifier_was_made_is_checked_as_it_is_now():
    scene = _scene([])
    path = _through_the_middle(scene)
    verifier = mut.Verifier(scene)
    assert verifier.verify(path, {}).feasible
    scene.obstacles.append(Obstacle(name="crate", geometry=[Box(size=[0.2, 0.2])]))
    check = verifier.verify(path, {})  # the same path: the kept verdict must not answer
    assert [v.kind for v in check.violations] == [mut.ROBOT_COLLISION]
    scene.obstacles[0].pose[1] = 0.3  # moved in place, out of the way
    assert verifier.verify(path, {}).feasible
    scene.obstacles[0].geometry[0].size[1] = 0.7  # grown in place, back across the path
    assert mut.ROBOT_COLLISION in [v.kind for v in verifier.verify(path, {}).violations]
    assert verifier.reloads == 3


# ------------------------------------------------------------------------------------------------
# 5c. Bounded work
# ------------------------------------------------------------------------------------------------

#: Boxes in the rail, their side (m) and the robot's radius (m).
RAIL_BOXES = 200
RAIL_SIDE = 0.1
RAIL_ROBOT = 0.1
#: A limit of poses low enough for a test to reach it in well under a second.
SMALL_LIMIT = 20_000


def _rail_scene(*robot) -> Scene:
    """The rail, and a robot (a disc by default) of half size RAIL_ROBOT touching its top."""
    boxes = [Obstacle(name=f"b{i}", mode="fixed", pose=[RAIL_SIDE * (i + 0.5), 0.0, 0.0],
                      geometry=[Box(size=[RAIL_SIDE, RAIL_SIDE])]) for i in range(RAIL_BOXES)]
    length = RAIL_SIDE * RAIL_BOXES
    y = RAIL_SIDE / 2 + RAIL_ROBOT  # touching the rail's top
    return _scene(boxes, list(robot) or [Disc(radius=RAIL_ROBOT)], start=(0.0, y, 0.0),
                  goal=(length, y, 0.0), workspace=(-0.5, length + 0.5, -0.5, 1.0))


def _box_rail_scene() -> Scene:
    """The rail with a square robot (its swept hull's separating axes certify its gaps)."""
    return _rail_scene(Box(size=[2 * RAIL_ROBOT, 2 * RAIL_ROBOT]))


def _turning_rail_scene() -> Scene:
    """The rail with a robot of a centred disc and a small one off its centre, which
    ``_turning`` paths turn: no swept certificate, so every gap touching the rail is bisected
    down to the touching gap."""
    return _rail_scene(Disc(radius=RAIL_ROBOT), Disc(radius=0.02, offset=[0.0, 0.05, 0.0]))


def _turning(path: np.ndarray) -> np.ndarray:
    """The path with its heading turned by 1 mrad at every other knot."""
    out = np.array(path, float)
    out[1::2, 2] = 1e-3
    return out


def _grazing(scene: Scene, passes: int) -> np.ndarray:
    """Back and forth along the rail at touching distance, knots on the boxes' corners."""
    a, b = np.array(scene.start), np.array(scene.goal)
    return np.array([a if k % 2 == 0 else b for k in range(passes + 1)])


@pytest.mark.parametrize("robot", ["disc", "box"])
def test_a_robot_grazing_a_rail_is_certified_without_bisection(robot):
    """Each gap's exact swept clearance (the disc's capsule, the box's swept hull, against the
    boxes) is 0: certified at once, where bisection went down to the touching gap on every one
    (about 64 poses each)."""
    scene = _rail_scene() if robot == "disc" else _box_rail_scene()
    path = _grazing(scene, 4)
    base = 4 * round(RAIL_SIDE * RAIL_BOXES / mut.DEFAULT_RESOLUTION) + 1
    for queries in mut.PATH_QUERIES:
        check = mut.Verifier(scene, queries=queries, max_poses=SMALL_LIMIT).verify(
            path, {}, goal_tolerance=math.inf)
        assert check.feasible and check.touching_gaps == 0
        assert check.checks <= base + len(path)


@pytest.mark.parametrize("robot", ["disc", "box"])
def test_the_swept_certificate_still_finds_a_dip_into_the_rail(robot):
    """A knot 1 mm into the rail between two clear ones: the swept shape overlaps, so the gap is
    bisected and the overlap reported."""
    scene = _rail_scene() if robot == "disc" else _box_rail_scene()
    x, y = 1.05, scene.start[1]  # over the middle of a box
    path = [[x - 0.004, y, 0.0], [x, y - 1e-3, 0.0], [x + 0.004, y, 0.0]]
    check = mut.Verifier(scene).verify(path, {}, goal_tolerance=math.inf)
    assert check.violations and {v.kind for v in check.violations} == {mut.ROBOT_COLLISION}
    assert max(v.depth for v in check.violations) == pytest.approx(1e-3)  # the box spans 3


def test_a_turning_robot_grazing_a_rail_stops_at_the_limit_and_is_not_feasible():
    scene = _turning_rail_scene()
    verifier = mut.Verifier(scene, max_poses=SMALL_LIMIT)
    check = verifier.verify(_turning(_grazing(scene, 4)), {}, goal_tolerance=math.inf)
    assert not check.feasible
    assert check.checks <= SMALL_LIMIT
    assert [v.kind for v in check.violations] == [mut.UNCERTIFIED]
    assert str(SMALL_LIMIT) in check.violations[0].message
    # A shorter grazing path with room for its bisection is feasible: touching is allowed.
    path = _turning(_straight(scene.start, [RAIL_SIDE * 20, scene.start[1], 0.0], 3))
    check = mut.Verifier(scene).verify(path, {}, goal_tolerance=math.inf)
    assert check.feasible and check.touching_gaps > 0


def test_the_reference_path_check_stops_at_the_limit_too():
    scene = _turning_rail_scene()
    verifier = mut.Verifier(scene, max_poses=2_000, queries="scenegraph")
    path = _turning(_straight(scene.start, [RAIL_SIDE * 20, scene.start[1], 0.0], 3))
    check = verifier.verify(path, {}, goal_tolerance=math.inf)
    assert [v.kind for v in check.violations] == [mut.UNCERTIFIED]
    assert check.checks <= 2_000


#: Vertices of the round robot polygon below, and the work limit its walk is given (vertex
#: pairs: a few hundred of its poses beside the rail).
ROUND_VERTICES = 200
SMALL_WORK = 2_000_000


def _round_rail_scene() -> Scene:
    """The rail with a robot polygon of ROUND_VERTICES vertices on the disc robot's circle."""
    a = np.linspace(0.0, 2.0 * math.pi, ROUND_VERTICES, endpoint=False)
    return _rail_scene(Polygon(vertices=np.c_[RAIL_ROBOT * np.cos(a),
                                              RAIL_ROBOT * np.sin(a)].tolist()))


def test_a_many_vertex_robot_turning_along_a_rail_stops_at_the_work_limit():
    """MAX_POSES alone let a 1,000-vertex robot turning along a rail run past 300 s: each pose
    costs its vertices times the boxes' within reach, so the walk also counts vertex pairs."""
    scene = _round_rail_scene()
    path = _turning(_grazing(scene, 2))
    verifier = mut.Verifier(scene, max_work=SMALL_WORK)
    check = verifier.verify(path, {}, goal_tolerance=math.inf)
    assert [v.kind for v in check.violations] == [mut.UNCERTIFIED]
    assert f"{SMALL_WORK:,} vertex pairs" in check.violations[0].message
    _, walk = verifier.check_path(path, {}, 10)
    assert walk.clear.work > SMALL_WORK and walk.checks < mut.MAX_POSES  # the work stopped it


def test_pairs_taken_in_chunks_give_the_same_verdict(monkeypatch):
    scene = _round_rail_scene()
    path = _turning(_straight(scene.start, [RAIL_SIDE * 3, scene.start[1], 0.0], 3))
    dip = [[1.046, scene.start[1], 0.0], [1.05, scene.start[1] - 1e-3, 0.0],
           [1.054, scene.start[1], 0.0]]
    whole = [mut.Verifier(scene).verify(p, {}, goal_tolerance=math.inf) for p in (path, dip)]
    monkeypatch.setattr(mut, "PAIR_CHUNK", 7)  # a pair or two per array operation
    chunked = [mut.Verifier(scene).verify(p, {}, goal_tolerance=math.inf) for p in (path, dip)]
    assert whole[0].feasible and not whole[1].feasible
    assert [c.to_dict() for c in chunked] == [c.to_dict() for c in whole]


def test_the_obstacle_pairs_check_stops_at_the_work_limit():
    """Condition 2 among many-vertex obstacles whose bounding circles meet: 100 such 1,000-vertex
    polygons took minutes of exact distances; past the limit the pairs left are uncertified."""
    a = np.linspace(0.0, 2.0 * math.pi, ROUND_VERTICES, endpoint=False)
    flat = np.c_[0.1 * np.cos(a), 0.02 * np.sin(a)].tolist()  # an ellipse 20 cm by 4 cm
    crates = [Obstacle(name=f"c{i}", pose=[0.0, 0.1 + 0.05 * i, 0.0],
                       geometry=[Polygon(vertices=flat)]) for i in range(5)]  # clear by 1 cm
    scene = _scene(crates, workspace=(-1.5, 1.5, -0.5, 0.5))
    path = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    assert mut.Verifier(scene).verify(path, {}).feasible
    check = mut.Verifier(scene, max_work=ROUND_VERTICES**2 * 6).verify(path, {})
    assert [(v.condition, v.kind) for v in check.violations] == [(2, mut.UNCERTIFIED)]
    assert f"{ROUND_VERTICES**2 * 6:,} vertex pairs" in check.violations[0].message


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_max_work_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="max_work"):
        mut.Verifier(_rail_scene(), max_work=bad)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_max_poses_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="max_poses"):
        mut.Verifier(_rail_scene(), max_poses=bad)


# ------------------------------------------------------------------------------------------------
# The degenerate-geometry fuzz, checked with shapely
# ------------------------------------------------------------------------------------------------

#: Cases of the degenerate-geometry generator in this test (the benchmark runs hundreds).
FUZZ_CASES = 16


def test_degenerate_geometry_fuzz_has_no_false_feasible():
    path = Path(__file__).parents[1] / "benchmarks" / "fuzz_geometry.py"
    spec = importlib.util.spec_from_file_location("fuzz_geometry", path)
    fuzz = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fuzz)
    summary, rows = fuzz.run(FUZZ_CASES, seed=3)
    assert summary["cases"] == FUZZ_CASES
    assert summary["certainly_overlapping"] > 0  # the oracle sees the overlaps it should
    assert summary["false_feasible"] == 0 and summary["exceptions"] == 0, [
        r for r in rows if r["problem"]]


#: Agreement (m) of the segment-polygon distance with shapely's on coordinates of order 1: a few
#: ulps of rounding in either.
SEGMENT_ATOL = 1e-12


def test_segment_polygon_distance_agrees_with_shapely():
    import shapely

    from mdmp_drake.plane_distances import Polygons, segment_polygon

    rng = np.random.default_rng(5)
    for _ in range(200):
        angles = np.sort(rng.uniform(0.0, 2 * np.pi, rng.integers(3, 8)))
        hull = shapely.MultiPoint(np.c_[np.cos(angles), np.sin(angles)] * rng.uniform(0.1, 1.0)
                                  + rng.uniform(-1.0, 1.0, 2)).convex_hull
        v = np.array(shapely.orient_polygons(hull).exterior.coords)[:-1]
        edges = np.roll(v, -1, axis=0) - v
        normals = np.c_[edges[:, 1], -edges[:, 0]] / np.hypot(*edges.T)[:, None]
        poly = Polygons.stack([(v, edges, normals, (normals * v).sum(axis=1))])
        a = rng.uniform(-2.0, 2.0, (1, 2))
        b = a + rng.uniform(-1.0, 1.0, (1, 2)) * rng.choice([0.0, 1.0])  # a point, or a segment
        seg = shapely.LineString([a[0], b[0]]) if np.any(a != b) else shapely.Point(a[0])
        assert segment_polygon(a, b, poly)[0] == pytest.approx(shapely.distance(seg, hull),
                                                               abs=SEGMENT_ATOL)


def test_a_10_um_square_does_not_jump_through_a_20_um_wall():
    """The jump of the disc test with a square robot: its swept hull crosses the wall, so the
    gap is bisected and the overlap found."""
    side = 2 * MICRO_RADIUS
    scene = _scene([Obstacle(name="wall", mode="fixed", geometry=[Box(size=[MICRO_WALL, 1e-3])])],
                   [Box(size=[side, side])], start=(-MICRO_STANDOFF, 0.0, 0.0),
                   goal=(MICRO_STANDOFF, 0.0, 0.0), workspace=(-1e-3, 1e-3, -1e-3, 1e-3))
    check = mut.verify(scene, [scene.start, scene.goal], {})
    assert [v.kind for v in check.violations] == [mut.ROBOT_COLLISION]
    assert check.violations[0].depth > MICRO_RADIUS


#: Classes of benchmarks/verify_attacks.py this test runs (the others take minutes together).
ATTACK_CLASSES = ("jump", "far vertex", "paths", "displacement", "collinear")


def test_the_hostile_pass_finds_no_false_feasible():
    path = Path(__file__).parents[1] / "benchmarks" / "verify_attacks.py"
    spec = importlib.util.spec_from_file_location("verify_attacks", path)
    attacks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(attacks)
    rows = [attacks.run_attack(*a) for a in attacks.attacks() if a[0] in ATTACK_CLASSES]
    rows += [attacks.run_python_attack(*a) for a in attacks.python_attacks()]
    assert sum(bool(r.get("oracle", {}).get("overlapping")) for r in rows) > 0  # it sees them
    assert [r for r in rows if r["problem"]] == []
