"""Tests for the scenes bundled in ``mdmp_drake.scenes``.

Besides loading every scene, this checks the claims the scene files make about themselves: the
IAS domain has 35 movable obstacles that start apart, and no collision-free path for the robot.
The path check is a proof, not a sample: a flood fill over a grid of robot-centre positions that
only ever over-approximates the free space (see ``reachable_cells``).
"""

import dataclasses
import math

import numpy as np
import pytest

import mdmp_drake.scenes as mut
from mdmp_drake.loader import load_scene_string
from mdmp_drake.scene import Disc, Scene, SceneError
from mdmp_drake.world import OBSTACLE, World, displaced_pose, shape_vertices

# Grid spacing of the flood fill over robot-centre positions, in meters. Each cell is tested at
# its centre against the robot radius less the half-diagonal (0.014 m here), so the spacing does
# not decide whether the proof is sound, only how much margin it needs. The tightest bundled scene
# is rotate_bar: its widest opening admits a disc of radius 0.026 m, against the robot's 0.05 m.
GRID_STEP = 0.02
# Margin of the analytic clearance against Drake's signed distances for the same points, in
# meters: both are exact for discs and boxes; for polygons, FCL's GJK on separated shapes is
# accurate to about 1e-3 m in the worst case (penetrations to 1e-6 m).
CLEARANCE_ATOL = 2e-3

EXPECTED_NAMES = ["doorway", "ias", "one_obstacle", "rotate_bar", "two_side_by_side"]


# ------------------------------------------------------------------------------------------------
# Analytic clearance and the flood fill
# ------------------------------------------------------------------------------------------------


def _place(pose, offset):
    """World pose (x, y, theta) of a shape with body pose ``pose`` and shape offset ``offset``."""
    bx, by, bth = pose
    x, y, th = offset
    c, s = math.cos(bth), math.sin(bth)
    return bx + c * x - s * y, by + s * x + c * y, bth + th


def shape_sdf(shape, pose, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Exact signed distance from the points (px, py) to a shape of a body at ``pose``."""
    cx, cy, th = _place(pose, shape.offset)
    if isinstance(shape, Disc):
        return np.hypot(px - cx, py - cy) - shape.radius
    c, s = math.cos(th), math.sin(th)
    v = shape_vertices(shape) @ np.array([[c, s], [-s, c]]) + [cx, cy]
    dist = np.full(np.shape(px), np.inf)
    inside = np.ones(np.shape(px), bool)
    for i in range(len(v)):  # convex and counter-clockwise: inside is left of every edge
        (ax, ay), (bx, by) = v[i], v[(i + 1) % len(v)]
        ex, ey, wx, wy = bx - ax, by - ay, px - ax, py - ay
        t = np.clip((wx * ex + wy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        dist = np.minimum(dist, np.hypot(wx - t * ex, wy - t * ey))
        inside &= ex * wy - ey * wx >= 0
    return np.where(inside, -dist, dist)


def clearance(scene: Scene, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest obstacle or wall (negative inside an obstacle).

    A disc robot of radius r centred at p is collision free exactly when clearance(p) >= r. The
    function is 1-Lipschitz (a minimum of distance functions).
    """
    xmin, xmax, ymin, ymax = scene.workspace
    c = np.minimum.reduce([px - xmin, xmax - px, py - ymin, ymax - py])
    for ob in scene.obstacles:
        for shape in ob.geometry:
            c = np.minimum(c, shape_sdf(shape, ob.pose, px, py))
    return c


def reachable_cells(scene: Scene, radius: float, step: float):
    """Flood fill from the start over grid cells that may hold a collision-free robot centre.

    A cell is kept when the clearance at its centre is at least ``radius - step / sqrt(2)``: since
    the clearance is 1-Lipschitz, every cell that holds a collision-free point is kept. A
    continuous collision-free path visits a chain of kept cells, each sharing an edge or a corner
    with the next, so the 8-connected fill reaches the goal's cell whenever such a path exists.
    An unreached goal is therefore a proof that none exists.

    Returns:
        (start cell kept, goal cell reached).
    """
    xmin, xmax, ymin, ymax = scene.workspace
    xs = np.arange(xmin + step / 2, xmax, step)
    ys = np.arange(ymin + step / 2, ymax, step)
    px, py = np.meshgrid(xs, ys, indexing="ij")
    kept = clearance(scene, px, py) >= radius - step / math.sqrt(2)

    def cell(p):
        return (min(int((p[0] - xmin) / step), len(xs) - 1),
                min(int((p[1] - ymin) / step), len(ys) - 1))

    start, goal = cell(scene.start), cell(scene.goal)
    reached = np.zeros_like(kept)
    reached[start] = kept[start]
    while True:
        grown = reached.copy()  # 3 x 3 dilation: rows, then columns
        grown[1:, :] |= reached[:-1, :]
        grown[:-1, :] |= reached[1:, :]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        grown &= kept
        if np.array_equal(grown, reached):
            return bool(kept[start]), bool(reached[goal])
        reached = grown


# ------------------------------------------------------------------------------------------------
# Every bundled scene
# ------------------------------------------------------------------------------------------------


def test_names():
    # The teaching scenes and the default; the paper's domains are tested in test_paper_scenes.
    assert set(EXPECTED_NAMES) <= set(mut.names())
    assert mut.names() == sorted(mut.names())
    assert mut.DEFAULT in mut.names()


@pytest.mark.parametrize("name", EXPECTED_NAMES)
def test_load(name):
    scene = mut.load(name)  # runs the geometry check as well
    assert scene.name == name
    assert mut.path(name).name == f"{name}.yaml"
    assert mut.path(name).is_file()


@pytest.mark.parametrize("name", EXPECTED_NAMES)
def test_file_starts_with_a_description(name):
    lines = mut.path(name).read_text().splitlines()
    assert lines[0].startswith("# ")
    assert len(lines[0]) > 20


@pytest.mark.parametrize("name", EXPECTED_NAMES)
def test_round_trip(name):
    scene = mut.load(name)
    assert load_scene_string(scene.to_yaml()) == scene


def test_default_is_ias():
    assert mut.load().name == "ias"


@pytest.mark.parametrize("name", ["nope", "", "../scene", "ias.yaml"])
def test_unknown_name_lists_available(name):
    with pytest.raises(SceneError) as info:
        mut.load(name)
    for available in EXPECTED_NAMES:
        assert available in str(info.value)


@pytest.mark.parametrize("name", mut.names())
def test_start_and_goal_clear(name):
    """The robot touches no obstacle (movable included) at the start and at the goal."""
    scene = mut.load(name)
    world = World(scene, robot_copies=1)
    for pose in (scene.start, scene.goal):
        world.set_robot_pose(pose)
        assert [c for c in world.robot_contacts(0.0) if c.distance < 0] == []


@pytest.mark.parametrize("name", EXPECTED_NAMES)
def test_no_collision_free_path(name):
    """Every bundled scene needs a displacement: its robot cannot reach the goal as it is."""
    scene = mut.load(name)
    (robot_disc,) = scene.robot.geometry
    assert isinstance(robot_disc, Disc) and robot_disc.offset == [0.0, 0.0, 0.0]
    start_kept, goal_reached = reachable_cells(scene, robot_disc.radius, GRID_STEP)
    assert start_kept
    assert not goal_reached


# ------------------------------------------------------------------------------------------------
# The IAS domain
# ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ias() -> Scene:
    return mut.load("ias")


def test_ias_layout(ias):
    assert ias.workspace == [-3.5, 3.5, -1.5, 1.5]
    assert ias.start == [-3.0, 0.0, 0.0]
    assert ias.goal == [3.0, 0.0, 0.0]
    assert ias.robot.model == "dct"
    assert ias.robot.geometry == [Disc(radius=0.2)]
    assert ias.robot.time_step == 0.1
    assert ias.robot.limits.lower == [-0.1, -0.05, -0.3]
    assert ias.robot.limits.upper == [0.1, 0.05, 0.3]
    assert len(ias.obstacles) == 35
    assert len(ias.movable()) == 35
    assert {o.mode for o in ias.obstacles} == {"translate"}
    kinds = [type(o.geometry[0]).__name__ for o in ias.obstacles]
    assert kinds.count("Disc") > len(kinds) / 2
    assert {"Disc", "Box", "Polygon"} <= set(kinds)
    for ob in ias.obstacles:
        for shape in ob.geometry:
            if isinstance(shape, Disc):
                assert 0.15 <= shape.radius <= 0.35


def test_ias_obstacles_start_apart(ias):
    world = World(ias, robot_copies=0)
    contacts = world.obstacle_contacts(0.0)
    assert [(c.a, c.b, c.distance) for c in contacts if c.distance < 0] == []


def test_ias_blocked_even_for_a_smaller_robot(ias):
    """The clutter blocks the room with margin: a robot of radius 0.15 m is stuck as well."""
    start_kept, goal_reached = reachable_cells(ias, 0.15, GRID_STEP)
    assert start_kept
    assert not goal_reached


# Displacements (obstacle index: (dx, dy) or dtheta) that open each bundled scene by hand; they are
# solutions, not minimal ones. For ias, the control removes the clutter altogether.
OPENINGS = {
    "one_obstacle": {0: (0.0, 0.1)},
    "doorway": {2: (1.0, 0.9)},
    "two_side_by_side": {0: (0.0, -0.18), 1: (0.0, 0.18)},
    "rotate_bar": {0: 0.7},
}


def _opened(name: str) -> Scene:
    scene = mut.load(name)
    if name == "ias":
        return dataclasses.replace(scene, obstacles=[])
    for i, d in OPENINGS[name].items():
        scene.obstacles[i].pose = list(displaced_pose(scene.obstacles[i], d))
    return scene


@pytest.mark.parametrize("name", EXPECTED_NAMES)
def test_flood_fill_finds_the_opened_path(name):
    """Control for the proof: once the blockage is displaced, the same fill reaches the goal."""
    scene = _opened(name)
    assert reachable_cells(scene, scene.robot.geometry[0].radius, GRID_STEP) == (True, True)


def test_analytic_clearance_matches_drake(ias):
    """The clearance used by the flood fill agrees with World's signed distances."""
    rng = np.random.default_rng(7)
    world = World(ias, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=False)
    radius = ias.robot.geometry[0].radius
    xmin, xmax, ymin, ymax = ias.workspace
    for _ in range(60):
        x, y = rng.uniform(xmin + radius, xmax - radius), rng.uniform(ymin + radius, ymax - radius)
        world.set_robot_pose([x, y, 0.0])
        drake = min(c.distance for c in world.robot_contacts(10.0) if c.b.kind == OBSTACLE)
        ours = float(min(shape_sdf(s, ob.pose, np.array(x), np.array(y))
                         for ob in ias.obstacles for s in ob.geometry)) - radius
        assert drake == pytest.approx(ours, abs=CLEARANCE_ATOL)
