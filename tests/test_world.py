"""Tests for ``mdmp_drake.world``: the q layout, displacements, and the signed-distance queries."""

import math

import numpy as np
import pytest
from pydrake.geometry import Role
from pydrake.math import RigidTransform, RotationMatrix

import mdmp_drake.world as mut
from mdmp_drake import scenes
from mdmp_drake.geometry import rotation_2d
from mdmp_drake.scene import Box, Disc, Obstacle, Polygon, Robot, Scene, SceneError, validate_scene

# Sphere-sphere and sphere-box signed distances are closed form in FCL: the error is a few ulps of
# the pose arithmetic on coordinates of order 1 m.
EXACT_ATOL = 1e-9
# Polygons are Drake Convex shapes, handled by FCL's GJK/EPA: penetration depths and touching
# contacts come out within 1e-6 m of the analytic value (measured over random placements), and so
# do separated distances in an edge's region; 1e-5 m leaves a decade of headroom. Near a polygon
# vertex, GJK on *separated* shapes stops early: measured errors reach 1.3e-3 m at distances of
# 0.1-0.3 m (always an over-estimate), so the separated cases below sit in edge regions.
CONVEX_ATOL = 1e-5
# The penetration normal lies in the plane z = 0: box pairs give z-components of order 1e-13,
# GJK/EPA on a sphere and a Convex of order 1e-7.
NORMAL_Z_ATOL = 1e-6
# Finite-difference step for the direction of the normal, in meters: small against the shapes
# (0.1-1 m), large against the distance errors above.
FD_STEP = 1e-3
# The distance along the normal grows at rate 1 for these smooth (disc) or flat (face) contacts,
# up to the distance errors divided by FD_STEP.
FD_RTOL = 1e-2

BIG_WORKSPACE = [-10.0, 10.0, -10.0, 10.0]


def make_scene(obstacles, robot=None, workspace=None) -> Scene:
    scene = Scene(name="test", robot=robot or Robot(geometry=[Disc(radius=0.2)]),
                  start=[0.0, 0.0, 0.0], goal=[0.0, 0.0, 0.0],
                  workspace=list(workspace or BIG_WORKSPACE), obstacles=list(obstacles))
    return validate_scene(scene)


def pair(world: mut.World, kind_a: str, kind_b: str, max_distance: float = 10.0) -> mut.Contact:
    """The single contact between an owner of ``kind_a`` and one of ``kind_b``."""
    found = [c for c in world.signed_distances(max_distance)
             if (c.a.kind, c.b.kind) == (kind_a, kind_b)]
    assert len(found) == 1, found
    return found[0]


def pose_of(world: mut.World, gid) -> RigidTransform:
    return world.query_object.GetPoseInWorld(gid)


def planar(x, y, theta) -> RigidTransform:
    return RigidTransform(RotationMatrix.MakeZRotation(theta), [x, y, 0.0])


def box_sdf(p, center, theta, size) -> float:
    """Signed distance from point p to a box (size x, y) at (center, theta)."""
    c, s = math.cos(theta), math.sin(theta)
    d = np.asarray(p, float) - center
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    q = np.abs(local) - np.asarray(size) / 2
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(max(q[0], q[1]), 0.0))


def polygon_sdf(p, vertices) -> float:
    """Signed distance from point p to a convex counter-clockwise polygon."""
    v = np.asarray(vertices, float)
    p = np.asarray(p, float)
    dist, inside = math.inf, True
    for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
        e, w = b - a, p - a
        t = min(max(float(np.dot(w, e) / np.dot(e, e)), 0.0), 1.0)
        dist = min(dist, float(np.linalg.norm(w - t * e)))
        inside &= e[0] * w[1] - e[1] * w[0] >= 0
    return -dist if inside else dist


def sat_depth(va: np.ndarray, vb: np.ndarray) -> float:
    """Penetration depth of two overlapping convex polygons (the smallest in-plane separation).

    In the plane, the minimum translation separating two convex polygons is along an edge normal
    of one of them, so the depth is the least overlap of their projections on those normals.
    """
    depth = math.inf
    for v in (va, vb):
        for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
            n = np.array([b[1] - a[1], a[0] - b[0]])
            n /= np.linalg.norm(n)
            pa, pb = va @ n, vb @ n
            depth = min(depth, min(pa.max() - pb.min(), pb.max() - pa.min()))
    return depth


def world_vertices(shape, pose) -> np.ndarray:
    X = planar(*pose) @ planar(*shape.offset)
    v = mut.shape_vertices(shape)
    return (X.rotation().matrix()[:2, :2] @ v.T).T + X.translation()[:2]


# ------------------------------------------------------------------------------------------------
# q layout and displacements
# ------------------------------------------------------------------------------------------------


@pytest.fixture
def mixed_world() -> mut.World:
    scene = make_scene([
        Obstacle(name="t0", mode="translate", pose=[1.0, 0.5, 0.7],
                 geometry=[Box(size=[0.4, 0.2], offset=[0.2, 0.1, 0.3])]),
        Obstacle(name="r1", mode="rotate", pose=[-1.0, 1.0, 0.4],
                 geometry=[Disc(radius=0.1, offset=[0.5, 0.0, 0.0])]),
        Obstacle(name="f2", mode="fixed", pose=[0.0, -3.0, 0.0], geometry=[Disc(radius=0.3)]),
        Obstacle(name="t3", mode="translate", pose=[3.0, 3.0, -0.2],
                 geometry=[Polygon(vertices=[[0, 0], [1, 0], [0, 1]]), Disc(radius=0.2)]),
    ])
    return mut.World(scene, robot_copies=2)


def test_q_layout(mixed_world):
    w = mixed_world
    assert w.nq == 2 * 3 + 2 + 1 + 0 + 2
    robot = w.robot_q_indices()
    assert robot.shape == (2, 3)
    idx = {"t0": w.obstacle_q_indices(0), "r1": w.obstacle_q_indices(1),
           "t3": w.obstacle_q_indices(3)}
    assert [len(v) for v in idx.values()] == [2, 1, 2]
    everything = sorted([*robot.ravel(), *idx["t0"], *idx["r1"], *idx["t3"]])
    assert everything == list(range(w.nq))  # disjoint, and the fixed obstacle has none
    names = w.plant.GetPositionNames(add_model_instance_prefix=False)
    for k in range(2):
        assert [names[i] for i in robot[k]] == [f"robot_{k}_planar_{s}" for s in ("x", "y", "qz")]
    assert [names[i] for i in idx["t0"]] == ["t0_dx_x", "t0_dy_x"]
    assert [names[i] for i in idx["r1"]] == ["r1_dtheta_q"]
    assert mut.World(make_scene([]), robot_copies=0).nq == 0


def test_robot_pose_moves_robot_geometry(mixed_world):
    w = mixed_world
    w.set_robot_pose([0.3, -0.4, 1.1], copy=1)
    np.testing.assert_array_equal(w.q[w.robot_q_indices()[1]], [0.3, -0.4, 1.1])
    np.testing.assert_array_equal(w.robot_pose_in_world(1), [0.3, -0.4, 1.1])
    (gid,) = w.geometry_ids(mut.ROBOT, 1)
    assert pose_of(w, gid).IsNearlyEqualTo(planar(0.3, -0.4, 1.1), EXACT_ATOL)
    (gid0,) = w.geometry_ids(mut.ROBOT, 0)
    assert pose_of(w, gid0).IsNearlyEqualTo(planar(0.0, 0.0, 0.0), EXACT_ATOL)
    w.set_robot_poses(np.array([[1.0, 2.0, 0.5], [-1.0, -2.0, -0.5]]))
    assert pose_of(w, gid0).IsNearlyEqualTo(planar(1.0, 2.0, 0.5), EXACT_ATOL)
    assert pose_of(w, gid).IsNearlyEqualTo(planar(-1.0, -2.0, -0.5), EXACT_ATOL)


@pytest.mark.parametrize("d", [(0.0, 0.0), (0.3, -0.2), (-1.5, 2.0)])
def test_translate_displacement_is_in_world_coordinates(mixed_world, d):
    """The obstacle's original pose is rotated (0.7 rad), yet (dx, dy) moves it along world x, y."""
    w = mixed_world
    ob = w.scene.obstacles[0]
    (gid,) = w.geometry_ids(mut.OBSTACLE, 0)
    w.set_displacement(0, d)
    expected = (planar(ob.pose[0] + d[0], ob.pose[1] + d[1], ob.pose[2])
                @ planar(*ob.geometry[0].offset))
    assert pose_of(w, gid).IsNearlyEqualTo(expected, EXACT_ATOL)
    np.testing.assert_allclose(w.obstacle_pose(0), [1.0 + d[0], 0.5 + d[1], 0.7], atol=0)


def test_translate_displacement_moves_every_shape(mixed_world):
    w = mixed_world
    ids = w.geometry_ids(mut.OBSTACLE, 3)
    assert len(ids) == 2
    before = [pose_of(w, g).translation().copy() for g in ids]  # the cache entry changes
    w.set_displacement(3, [-0.25, 0.75])
    for g, p in zip(ids, before, strict=True):
        np.testing.assert_allclose(pose_of(w, g).translation(), p + np.array([-0.25, 0.75, 0.0]),
                                   atol=EXACT_ATOL)


@pytest.mark.parametrize("dtheta", [0.0, 0.5, -2.0])
def test_rotate_displacement_turns_about_the_pose_origin(mixed_world, dtheta):
    w = mixed_world
    (gid,) = w.geometry_ids(mut.OBSTACLE, 1)
    w.set_displacement(1, dtheta)
    expected = planar(-1.0, 1.0, 0.4 + dtheta) @ planar(0.5, 0.0, 0.0)
    assert pose_of(w, gid).IsNearlyEqualTo(expected, EXACT_ATOL)
    np.testing.assert_allclose(w.obstacle_pose(1), [-1.0, 1.0, 0.4 + dtheta])


def test_fixed_obstacle_is_welded(mixed_world):
    w = mixed_world
    (gid,) = w.geometry_ids(mut.FIXED, 2)
    w.set_q(np.linspace(-1, 1, w.nq))
    assert pose_of(w, gid).IsNearlyEqualTo(planar(0.0, -3.0, 0.0), EXACT_ATOL)
    np.testing.assert_array_equal(w.obstacle_pose(2), [0.0, -3.0, 0.0])


def test_set_and_reset_displacements(mixed_world):
    w = mixed_world
    w.set_displacements({0: [0.1, 0.2], 1: 0.3})
    np.testing.assert_array_equal(w.q[w.obstacle_q_indices(0)], [0.1, 0.2])
    np.testing.assert_array_equal(w.q[w.obstacle_q_indices(1)], [0.3])
    w.set_displacements({3: [1.0, 1.0]})  # the others keep theirs
    np.testing.assert_array_equal(w.q[w.obstacle_q_indices(0)], [0.1, 0.2])
    w.reset_displacements()
    for i in (0, 1, 3):
        np.testing.assert_array_equal(w.q[w.obstacle_q_indices(i)], 0.0)


def test_displaced_pose():
    ob = Obstacle(name="o", mode="translate", pose=[1.0, 2.0, 0.5])
    np.testing.assert_array_equal(mut.displaced_pose(ob, [0.1, -0.1]), [1.1, 1.9, 0.5])
    ob.mode = "rotate"
    np.testing.assert_array_equal(mut.displaced_pose(ob, 0.25), [1.0, 2.0, 0.75])
    ob.mode = "fixed"
    np.testing.assert_array_equal(mut.displaced_pose(ob, 0.25), [1.0, 2.0, 0.5])


# ------------------------------------------------------------------------------------------------
# Signed distances against analytic values
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("p", [(0.0, 0.0), (0.3, 0.1), (-0.45, 0.2), (0.5, 0.0), (1.2, -0.7),
                               (-3.0, 2.0)])
def test_disc_disc_distance(p):
    r1, r2, c2 = 0.2, 0.3, np.array([0.1, -0.05])
    w = mut.World(make_scene([Obstacle(name="o", pose=[*c2, 0.4], geometry=[Disc(radius=r2)])],
                             robot=Robot(geometry=[Disc(radius=r1)])))
    w.set_robot_pose([p[0], p[1], 0.3])
    c = pair(w, mut.ROBOT, mut.OBSTACLE)
    gap = float(np.linalg.norm(np.subtract(p, c2)))
    assert c.distance == pytest.approx(gap - r1 - r2, abs=EXACT_ATOL)
    assert np.linalg.norm(c.normal) == pytest.approx(1.0)
    if gap > 0:
        u = (c2 - p) / gap  # from the robot towards the obstacle
        np.testing.assert_allclose(c.normal, u, atol=EXACT_ATOL)
        np.testing.assert_allclose(c.p_a, p + r1 * u, atol=EXACT_ATOL)
        np.testing.assert_allclose(c.p_b, c2 - r2 * u, atol=EXACT_ATOL)


BOX_CENTER, BOX_THETA, BOX_SIZE = np.array([0.3, -0.2]), 0.5, [1.0, 0.6]


@pytest.mark.parametrize("local", [
    (0.0, 0.0),      # deep inside
    (0.4, 0.1),      # inside, nearest the +x face
    (0.55, 0.0),     # centre just outside the +x face, disc penetrating
    (0.0, 0.45),     # separated from the +y face
    (0.8, 0.6),      # separated, nearest a corner
    (-0.62, -0.41),  # overlapping a corner
])
def test_box_disc_distance(local):
    r = 0.2
    w = mut.World(make_scene([Obstacle(name="b", pose=[*BOX_CENTER, BOX_THETA],
                                       geometry=[Box(size=BOX_SIZE)])],
                             robot=Robot(geometry=[Disc(radius=r)])))
    c, s = math.cos(BOX_THETA), math.sin(BOX_THETA)
    p = BOX_CENTER + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    w.set_robot_pose([p[0], p[1], 0.0])
    contact = pair(w, mut.ROBOT, mut.OBSTACLE)
    assert contact.distance == pytest.approx(box_sdf(p, BOX_CENTER, BOX_THETA, BOX_SIZE) - r,
                                             abs=EXACT_ATOL)


TRIANGLE = [[0.0, 0.0], [1.0, 0.0], [0.3, 0.8]]


@pytest.mark.parametrize("p", [
    (0.4, 0.3),    # centre inside
    (0.5, -0.1),   # centre outside the bottom edge, penetrating
    (1.1, 0.05),   # overlapping the right vertex
    (0.5, -0.35),  # separated from the bottom edge
    (0.9, 0.6),    # separated from the right edge
    (-0.3, 0.45),  # separated from the left edge
])
def test_polygon_disc_distance(p):
    r = 0.2
    w = mut.World(make_scene([Obstacle(name="p", geometry=[Polygon(vertices=TRIANGLE)])],
                             robot=Robot(geometry=[Disc(radius=r)])))
    w.set_robot_pose([p[0], p[1], 0.0])
    c = pair(w, mut.ROBOT, mut.OBSTACLE)
    assert c.distance == pytest.approx(polygon_sdf(p, TRIANGLE) - r, abs=CONVEX_ATOL)


def test_polygon_disc_touching_is_zero():
    """A disc placed exactly against a polygon edge or vertex reports distance ~0 (not < 0)."""
    r = 0.2
    w = mut.World(make_scene([Obstacle(name="p", geometry=[Polygon(vertices=TRIANGLE)])],
                             robot=Robot(geometry=[Disc(radius=r)])))
    for p in ([0.5, -r], [1.0 + r, 0.0], [0.3, 0.8 + r]):
        w.set_robot_pose([*p, 0.0])
        assert abs(pair(w, mut.ROBOT, mut.OBSTACLE).distance) < CONVEX_ATOL


def test_polygon_offset_and_pose():
    """A polygon's offset and its obstacle's pose both place it in the world."""
    r, pose = 0.1, [1.0, -1.0, 0.6]
    shape = Polygon(vertices=TRIANGLE, offset=[0.2, 0.1, -0.3])
    w = mut.World(make_scene([Obstacle(name="p", pose=pose, geometry=[shape])],
                             robot=Robot(geometry=[Disc(radius=r)])))
    verts = world_vertices(shape, pose)
    centroid = verts.mean(axis=0)
    w.set_robot_pose([*centroid, 0.0])
    assert pair(w, mut.ROBOT, mut.OBSTACLE).distance == pytest.approx(
        polygon_sdf(centroid, verts) - r, abs=CONVEX_ATOL)


# ------------------------------------------------------------------------------------------------
# The penetration normal
# ------------------------------------------------------------------------------------------------


def raw_normals_z(world: mut.World) -> list[float]:
    results = world.query_object.ComputeSignedDistancePairwiseClosestPoints(0.0)
    return [float(r.nhat_BA_W[2]) for r in results]


@pytest.mark.parametrize("p", [(0.0, 0.0), (0.1, 0.05), (1.0, 0.3), (-0.3, 0.7)])
def test_deep_disc_in_box_normal_in_plane(p):
    """A disc robot deep inside a large box: the depth is the in-plane one, the normal flat."""
    r, size = 0.2, [3.0, 2.0]
    w = mut.World(make_scene([Obstacle(name="big", geometry=[Box(size=size)])],
                             robot=Robot(geometry=[Disc(radius=r)])))
    w.set_robot_pose([*p, 0.0])
    c = pair(w, mut.ROBOT, mut.OBSTACLE, 0.0)
    assert c.distance == pytest.approx(box_sdf(p, [0.0, 0.0], 0.0, size) - r, abs=EXACT_ATOL)
    assert max(abs(z) for z in raw_normals_z(w)) < NORMAL_Z_ATOL
    assert np.linalg.norm(c.normal) == pytest.approx(1.0)


@pytest.mark.parametrize(("robot_shape", "pose"), [
    (Box(size=[0.6, 0.4]), (0.0, 0.0, 0.0)),
    (Box(size=[0.6, 0.4]), (0.1, 0.05, 0.3)),
    (Box(size=[0.6, 0.4]), (1.3, 0.7, 0.7)),
    (Polygon(vertices=[[0.0, 0.0], [0.5, 0.0], [0.2, 0.4]]), (-0.2, 0.1, 1.2)),
])
def test_deep_box_box_normal_in_plane(robot_shape, pose):
    """Box (or polygon) robot inside a large rotated box: depth from SAT, normal in the plane."""
    big, big_pose = Box(size=[3.0, 2.0]), [0.1, 0.2, 0.3]
    w = mut.World(make_scene([Obstacle(name="big", pose=big_pose, geometry=[big])],
                             robot=Robot(geometry=[robot_shape])))
    w.set_robot_pose(pose)
    c = pair(w, mut.ROBOT, mut.OBSTACLE, 0.0)
    depth = sat_depth(world_vertices(robot_shape, pose), world_vertices(big, big_pose))
    assert c.distance == pytest.approx(-depth, abs=CONVEX_ATOL)
    assert max(abs(z) for z in raw_normals_z(w)) < NORMAL_Z_ATOL


def distance_after_moving_b(world, contact, step) -> float:
    """Distance of the same pair after translating obstacle b by ``step`` along the normal."""
    i = contact.b.index
    world.set_displacement(i, np.asarray(world.q[world.obstacle_q_indices(i)]) +
                           step * contact.normal)
    (moved,) = [c for c in world.signed_distances(10.0) if (c.a, c.b) == (contact.a, contact.b)]
    return moved.distance


@pytest.mark.parametrize(("robot_pose", "shape"), [
    ((0.1, 0.05, 0.0), Disc(radius=0.3)),       # penetrating discs
    ((0.9, -0.4, 0.0), Disc(radius=0.3)),       # separated discs
    ((0.2, 0.1, 0.0), Box(size=[1.0, 0.6])),    # disc centre inside the box
    ((0.0, 0.55, 0.0), Box(size=[1.0, 0.6])),   # disc against the +y face
    ((0.3, -0.2, 0.4), Polygon(vertices=TRIANGLE)),
])
def test_normal_points_to_increase_distance(robot_pose, shape):
    """Moving obstacle b along ``normal`` increases the distance at rate 1 (against it: -1)."""
    w = mut.World(make_scene([Obstacle(name="o", pose=[0.0, 0.0, 0.2], geometry=[shape])]))
    w.set_robot_pose(robot_pose)
    c = pair(w, mut.ROBOT, mut.OBSTACLE)
    forward = distance_after_moving_b(w, c, FD_STEP)
    w.reset_displacements()
    backward = distance_after_moving_b(w, c, -FD_STEP)
    assert forward - c.distance == pytest.approx(FD_STEP, rel=FD_RTOL)
    assert c.distance - backward == pytest.approx(FD_STEP, rel=FD_RTOL)


def test_obstacle_pair_normal_and_order():
    """For two obstacles, a is the lower index and moving b along the normal separates them."""
    w = mut.World(make_scene([
        Obstacle(name="o0", pose=[0.0, 0.0, 0.0], geometry=[Disc(radius=0.3)]),
        Obstacle(name="o1", pose=[0.4, 0.3, 0.0], geometry=[Box(size=[0.4, 0.4])]),
    ]), robot_copies=0)
    (c,) = w.obstacle_contacts(0.0)
    assert (c.a, c.b) == (mut.GeometryOwner(mut.OBSTACLE, 0, 0),
                          mut.GeometryOwner(mut.OBSTACLE, 1, 0))
    assert c.distance < 0
    assert distance_after_moving_b(w, c, FD_STEP) - c.distance == pytest.approx(FD_STEP,
                                                                                 rel=FD_RTOL)


# ------------------------------------------------------------------------------------------------
# Filtering, walls and the scene check
# ------------------------------------------------------------------------------------------------


def test_robot_copies_do_not_collide_with_each_other():
    w = mut.World(make_scene([Obstacle(name="o", pose=[0.1, 0.0, 0.0],
                                       geometry=[Disc(radius=0.3)])]), robot_copies=3)
    w.set_robot_poses(np.zeros((3, 3)))  # all copies on top of each other and of the obstacle
    contacts = w.signed_distances(0.0)
    assert not [c for c in contacts if c.a.kind == mut.ROBOT and c.b.kind == mut.ROBOT]
    assert sorted(c.a.index for c in contacts if c.b.kind == mut.OBSTACLE) == [0, 1, 2]
    assert all(c.a.kind == mut.ROBOT for c in w.robot_contacts(0.0))


@pytest.fixture
def crowded_scene() -> Scene:
    """Two overlapping obstacles, one of them also over a wall; a fixed box near the -y wall."""
    return make_scene([
        Obstacle(name="o0", pose=[1.6, 0.0, 0.0], geometry=[Disc(radius=0.3)]),
        Obstacle(name="o1", pose=[1.9, 0.0, 0.0], geometry=[Disc(radius=0.3)]),
        Obstacle(name="f", mode="fixed", pose=[0.0, -0.6, 0.0], geometry=[Box(size=[0.4, 0.4])]),
    ], workspace=[-2.0, 2.0, -1.0, 1.0])


def test_obstacle_pairs_reported(crowded_scene):
    w = mut.World(crowded_scene, robot_copies=1, obstacle_pairs=True)
    w.set_robot_pose([1.6, 0.0, 0.0])
    kinds = {(c.a.kind, c.a.index, c.b.kind) for c in w.obstacle_contacts(0.0)}
    assert (mut.OBSTACLE, 0, mut.OBSTACLE) in kinds
    assert (mut.OBSTACLE, 1, mut.WALL) in kinds


def test_obstacle_pairs_filtered(crowded_scene):
    w = mut.World(crowded_scene, robot_copies=1, obstacle_pairs=False)
    w.set_robot_pose([1.6, 0.0, 0.0])
    assert w.obstacle_contacts(1.0) == []
    assert {c.b.index for c in w.robot_contacts(0.0) if c.b.kind == mut.OBSTACLE} == {0, 1}


@pytest.mark.parametrize(("flag", "kinds"), [(True, {mut.FIXED, mut.WALL}), (False, set())])
def test_robot_fixed_pairs_filtered(crowded_scene, flag, kinds):
    w = mut.World(crowded_scene, robot_copies=1, robot_fixed_pairs=flag)
    w.set_robot_pose([0.0, -0.9, 0.0])  # over the fixed box and the -y wall
    assert {c.b.kind for c in w.robot_contacts(0.0)} == kinds


@pytest.mark.parametrize(("pose", "wall", "depth"), [
    ((-1.95, 0.0, 0.0), 0, 0.15),
    ((1.9, 0.3, 0.0), 1, 0.1),
    ((0.5, -1.0, 0.0), 2, 0.2),
    ((-0.5, 1.05, 0.0), 3, 0.25),
])
def test_robot_past_the_boundary_touches_a_wall(pose, wall, depth):
    w = mut.World(make_scene([], workspace=[-2.0, 2.0, -1.0, 1.0]))
    w.set_robot_pose(pose)
    (c,) = w.robot_contacts(0.0)
    assert (c.b.kind, c.b.index) == (mut.WALL, wall)
    assert c.distance == pytest.approx(-depth, abs=EXACT_ATOL)


def test_robot_inside_the_workspace_touches_no_wall():
    w = mut.World(make_scene([], workspace=[-2.0, 2.0, -1.0, 1.0]))
    for pose in ([0.0, 0.0, 0.0], [-1.8, 0.0, 0.0], [1.8, 0.8, 0.0]):  # the last ones touch
        w.set_robot_pose(pose)
        assert [c for c in w.robot_contacts(0.0) if c.distance < -EXACT_ATOL] == []


def test_obstacle_pushed_into_a_wall():
    w = mut.World(make_scene([Obstacle(name="o", geometry=[Disc(radius=0.3)])],
                             workspace=[-2.0, 2.0, -1.0, 1.0]), robot_copies=0)
    assert w.obstacle_contacts(0.0) == []
    w.set_displacement(0, [0.0, 0.8])
    (c,) = w.obstacle_contacts(0.0)
    assert (c.a.kind, c.b.kind, c.b.index) == (mut.OBSTACLE, mut.WALL, 3)
    assert c.distance == pytest.approx(-0.1, abs=EXACT_ATOL)


def _pillar_scene(start, goal=(1.5, 0.0, 0.0), mode="fixed") -> Scene:
    scene = make_scene([Obstacle(name="pillar", mode=mode, pose=[0.0, 0.0, 0.0],
                                 geometry=[Box(size=[0.4, 0.4])])],
                       workspace=[-2.0, 2.0, -1.0, 1.0])
    scene.start, scene.goal = list(start), list(goal)
    return scene


@pytest.mark.parametrize(("start", "goal", "field"), [
    ((0.1, 0.1, 0.0), (1.5, 0.0, 0.0), "start"),    # inside the fixed pillar
    ((-0.35, 0.0, 0.0), (1.5, 0.0, 0.0), "start"),  # overlapping it by 5 cm
    ((-1.5, 0.0, 0.0), (0.0, 0.3, 0.0), "goal"),
    ((-1.9, 0.0, 0.0), (1.5, 0.0, 0.0), "start"),   # overlapping the workspace boundary
])
def test_check_scene_geometry_rejects(start, goal, field):
    with pytest.raises(SceneError) as info:
        mut.check_scene_geometry(_pillar_scene(start, goal), source="pillar.yaml")
    assert info.value.field == field
    assert "pillar.yaml" in str(info.value)


def test_check_scene_geometry_accepts():
    mut.check_scene_geometry(_pillar_scene((-1.5, 0.0, 0.0)))
    mut.check_scene_geometry(_pillar_scene((-0.4, 0.0, 0.0)))  # touching the pillar
    mut.check_scene_geometry(_pillar_scene((0.0, 0.0, 0.0), mode="translate"))  # movable: pushed


def test_check_scene_geometry_obstacle_outside():
    scene = make_scene([Obstacle(name="o", pose=[1.9, 0.0, 0.0], geometry=[Disc(radius=0.3)])],
                       workspace=[-2.0, 2.0, -1.0, 1.0])
    with pytest.raises(SceneError) as info:
        mut.check_scene_geometry(scene)
    assert info.value.field == "obstacles[0].pose"


def test_check_scene_geometry_obstacle_far_outside():
    scene = make_scene([Obstacle(name="o", pose=[10.0, 0.0, 0.0], geometry=[Disc(radius=0.3)])],
                       workspace=[-2.0, 2.0, -1.0, 1.0])
    with pytest.raises(SceneError):
        mut.check_scene_geometry(scene)


# ------------------------------------------------------------------------------------------------
# Subsets, welded obstacles, swept hulls
# ------------------------------------------------------------------------------------------------


def _hull_halfplanes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(outward normals, offsets) of the edges of the convex hull of ``points`` (monotone
    chain): p is in the hull when normals @ p <= offsets."""
    pts = sorted(map(tuple, np.round(points, 15)))

    def chain(seq):
        out = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out

    hull = np.array(chain(pts)[:-1] + chain(pts[::-1])[:-1])
    e = np.roll(hull, -1, axis=0) - hull
    n = np.c_[e[:, 1], -e[:, 0]] / np.hypot(e[:, 0], e[:, 1])[:, None]
    return n, (n * hull).sum(1)


# Containment is exact up to rounding of the ~1 m coordinates.
HULL_ATOL = 1e-12


@pytest.mark.parametrize("turn", [0.0, 0.04, 0.3, 1.0])
def test_swept_hulls_hold_everything_the_robot_sweeps(turn):
    shapes = [Box(size=[0.6, 0.05], offset=[0.3, 0.0, 0.0]),
              Disc(radius=0.1, offset=[0.0, 0.2, 0.0]),
              Polygon(vertices=[[0.0, 0.0], [0.2, 0.0], [0.1, 0.15]], offset=[-0.2, 0.0, 0.5])]
    poses = np.array([[0.0, 0.0, 0.0], [0.3, 0.1, turn], [0.3, 0.4, -turn]])
    pieces = mut.swept_hulls(shapes, poses)
    planes = {id(q): _hull_halfplanes(q.points) for q in pieces if q.points is not None}
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    for k in range(len(poses) - 1):
        for j, shape in enumerate(shapes):
            if isinstance(shape, Disc):  # points on the disc's circle
                local = np.c_[np.cos(a), np.sin(a)] * shape.radius + shape.offset[:2]
            else:
                local = (mut.shape_vertices(shape) @ rotation_2d(shape.offset[2]).T
                         + shape.offset[:2])
            mine = [q for q in pieces if q.segment == k and q.shape == j]
            for s in np.linspace(0.0, 1.0, 101):
                x = poses[k] + s * (poses[k + 1] - poses[k])
                pts = local @ rotation_2d(x[2]).T + x[:2]
                inside = np.zeros(len(pts), bool)
                for q in mine:
                    if q.points is None:
                        ab = q.p1 - q.p0
                        t = np.clip((pts - q.p0) @ ab / max(ab @ ab, 1e-300), 0, 1)
                        gap = np.hypot(*(pts - q.p0 - t[:, None] * ab).T) - q.radius
                    else:
                        n, off = planes[id(q)]
                        gap = (pts @ n.T - off).max(axis=1)
                    inside |= gap <= HULL_ATOL
                assert inside.all(), (turn, k, s, j, pts[~inside])


def test_swept_hulls_split_long_turns():
    shapes = [Box(size=[0.6, 0.05], offset=[0.3, 0.0, 0.0])]
    pieces = mut.swept_hulls(shapes, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    assert len(pieces) == math.ceil(1.0 / mut.HULL_MAX_TURN)
    one = mut.swept_hulls(shapes, np.array([[0.5, 0.5, 0.2]]))
    assert len(one) == 1 and one[0].segment == 0


def test_ghost_hull_world_has_one_geometry_per_segment_and_shape():
    robot = Robot(geometry=[Box(size=[0.6, 0.05], offset=[0.3, 0.0, 0.0]),
                            Box(size=[0.05, 0.3], offset=[0.0, 0.15, 0.0])])
    scene = make_scene([Obstacle(name="a", mode="translate", pose=[1.0, 1.0, 0.0],
                                 geometry=[Disc(radius=0.2)])], robot=robot)
    path = np.linspace([-1.0, 0.0, 0.0], [1.0, 0.0, 0.02], 11)
    world = mut.World(scene, robot_copies=0, ghosts=path, ghost_hulls=True)
    ghosts = [o for o in world.owners.values() if o.kind == mut.GHOST]
    assert len(ghosts) == 10 * 2
    # The disc obstacle 1 m above the path: its distance to the swept area of the vertical bar
    # (top at y = 0.3) is 1.0 - 0.3 - 0.2 = 0.5 m, to within the rotation bound (~1e-5 m).
    d = min(c.distance for c in world.signed_distances(1.0) if c.b.kind == mut.GHOST)
    assert d == pytest.approx(0.5, abs=1e-3)


def test_point_set_diameter_is_the_pairwise_formula_to_the_last_bit():
    # The swept hulls' prism heights used the full pairwise array; the shorter form must give
    # the same float (sqrt is monotone, dx^2 + dy^2 summed in the same order), or the ghosts'
    # Convex vertices, and SceneGraph's numbers on them, would change.
    rng = np.random.default_rng(7)
    for _ in range(500):
        v = rng.normal(size=(int(rng.integers(1, 70)), 2)) * 10 ** rng.uniform(-6, 2)
        diff = v[:, None, :] - v[None, :, :]
        assert mut.point_set_diameter(v) == float(np.sqrt((diff**2).sum(-1)).max())
    assert mut.shape_diameter(Box(size=[0.3, 0.4])) == pytest.approx(0.5, abs=1e-15)


def test_hull_vertices_are_the_drake_hull_read_once_per_world():
    robot = Robot(geometry=[Box(size=[0.6, 0.05], offset=[0.3, 0.0, 0.0])])
    scene = make_scene([Obstacle(name="a", mode="translate", pose=[1.0, 1.0, 0.0],
                                 geometry=[Disc(radius=0.2)])], robot=robot)
    path = np.linspace([-1.0, 0.0, 0.0], [1.0, 0.0, 0.02], 4)
    world = mut.World(scene, robot_copies=0, ghosts=path, ghost_hulls=True)
    gid = next(g for g, o in world.owners.items() if o.kind == mut.GHOST)
    hull = world.query_object.inspector().GetShape(gid).GetConvexHull()
    want = np.array([hull.vertex(k) for k in range(hull.num_vertices())])
    got = world.hull_vertices(gid)
    assert np.array_equal(got, want)
    assert world.hull_vertices(gid) is got  # kept, not read again
    other = mut.World(scene, robot_copies=0, ghosts=path, ghost_hulls=True)
    with pytest.raises(RuntimeError):  # a geometry of another world is not this one's
        other.hull_vertices(gid)


def test_a_world_without_illustration_answers_queries_the_same():
    # Worlds that are only queried skip the illustration shapes; the proximity geometry, its
    # order and every pair's numbers stay those of the illustrated world.
    obstacles = [Obstacle(name="b", mode="translate", pose=[0.3, 0.1, 0.4],
                          geometry=[Box(size=[0.4, 0.2])]),
                 Obstacle(name="p", mode="rotate", pose=[-0.2, 0.0, 0.0],
                          geometry=[Polygon(vertices=[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]])])]
    scene = make_scene(obstacles)
    worlds = [mut.World(scene, robot_copies=2, illustrate=flag) for flag in (True, False)]
    shown = [w.scene_graph.model_inspector().NumGeometriesWithRole(Role.kIllustration)
             for w in worlds]
    assert shown[0] > 0 and shown[1] == 0
    rows = []
    for world in worlds:
        world.set_robot_poses(np.array([[0.1, 0.0, 0.3], [0.25, 0.2, -1.0]]))
        rows.append([(c.a, c.b, c.distance, *c.normal, *c.p_a, *c.p_b)
                     for c in world.signed_distances(0.5)])
    assert rows[0] and rows[0] == rows[1]


def test_world_over_a_subset_keeps_scene_indices():
    obstacles = [Obstacle(name=f"o{i}", mode="translate", pose=[i * 1.0, 0.0, 0.0],
                          geometry=[Disc(radius=0.2)]) for i in range(5)]
    scene = make_scene(obstacles)
    world = mut.World(scene, robot_copies=1, obstacles=[1, 3])
    assert {o.index for o in world.owners.values() if o.kind == mut.OBSTACLE} == {1, 3}
    assert world.nq == 3 + 4
    world.set_displacement(3, [0.5, 0.0])
    np.testing.assert_allclose(world.obstacle_pose(3), [3.5, 0.0, 0.0], atol=EXACT_ATOL)
    with pytest.raises(ValueError, match="obstacle indices"):
        mut.World(scene, obstacles=[7])


def test_welded_obstacles_have_no_joints_and_still_collide():
    obstacles = [Obstacle(name=f"o{i}", mode="translate", pose=[i * 1.0, 0.0, 0.0],
                          geometry=[Disc(radius=0.2)]) for i in range(3)]
    scene = make_scene(obstacles)
    world = mut.World(scene, robot_copies=1, anchored=True)
    assert world.nq == 3
    world.set_robot_pose([1.0, 0.3, 0.0])
    c = pair(world, mut.ROBOT, mut.OBSTACLE, 0.5)
    assert c.b.index == 1 and c.distance == pytest.approx(-0.1, abs=EXACT_ATOL)
    some = mut.World(scene, robot_copies=0, anchored=[0, 2])
    assert some.nq == 2 and some.obstacle_q_indices(1) == [0, 1]


@pytest.mark.parametrize("name", ["ias", "ias_dct_less", "rotate_bar", "sofa"])
def test_joint_poses_weld_obstacles_where_their_joints_put_them(name):
    # Drake's joint frames for an axis that is not a coordinate axis add round-off to a turned
    # translate obstacle's pose; welded at ``joint_poses``, every geometry stands exactly where
    # the world with joints puts it (the planner's plans depend on it to the last bit).
    scene = scenes.load(name)
    movable = [i for i, ob in enumerate(scene.obstacles) if ob.mode != "fixed"]
    jointed = mut.World(scene, robot_copies=0)
    welded = mut.World(scene, robot_copies=0, anchored=True,
                       rest_poses=mut.joint_poses(scene, movable))
    assert welded.nq == 0 < jointed.nq
    for i in movable:
        for a, b in zip(jointed.geometry_ids(mut.OBSTACLE, i),
                        welded.geometry_ids(mut.OBSTACLE, i), strict=True):
            np.testing.assert_array_equal(pose_of(welded, b).GetAsMatrix4(),
                                          pose_of(jointed, a).GetAsMatrix4())


def test_joint_poses_differ_from_the_scene_pose_by_round_off_only():
    scene = scenes.load("ias_dct_less")
    turned = [i for i, ob in enumerate(scene.obstacles) if ob.pose[2] != 0.0]
    poses = mut.joint_poses(scene, turned)
    diff = [np.abs(poses[i].GetAsMatrix4()
                   - mut.planar_transform(scene.obstacles[i].pose).GetAsMatrix4()).max()
            for i in turned]
    # Some differ (which is why the planner welds at these poses), none by more than a few ulp.
    assert 0.0 < max(diff) < 1e-14


def test_local_worlds_hold_every_obstacle_a_covered_robot_can_touch():
    # The argument of ``LocalWorlds``: a robot within ``reach`` of a centre can reach only
    # obstacles whose bounding circle lies within ``radius`` of that centre. Robots placed at
    # 90-100 % of the reach, in every direction, on a 300-disc clutter.
    from mdmp_drake.generate import clutter_scene

    scene = clutter_scene(300, seed=2)
    extent = mut.geometry_extent(scene.robot.geometry)
    worlds = mut.LocalWorlds(scene, 2.0, lambda near: near)
    origins = np.array([o.pose[:2] for o in scene.obstacles])
    rho = np.array([mut.geometry_extent(o.geometry) for o in scene.obstacles])
    rng = np.random.default_rng(0)
    rim = 0.0
    for _ in range(50):
        centre = rng.uniform(-8.0, 8.0, 2)
        held = set(worlds.build(centre[None]))
        angle = rng.uniform(0, 2 * np.pi, 40)
        p = centre + worlds.reach * rng.uniform(0.9, 1.0, (40, 1)) * np.column_stack(
            [np.cos(angle), np.sin(angle)])
        beyond = centre + 1.01 * worlds.reach * np.array([[np.cos(angle[0]), np.sin(angle[0])]])
        assert worlds.covers(p) and not worlds.covers(beyond)
        touchable = np.linalg.norm(origins[None] - p[:, None], axis=2) - rho <= extent
        found = np.nonzero(touchable.any(axis=0))[0]
        assert set(found.tolist()) <= held
        if len(found):
            rim = max(rim, float(np.max(np.linalg.norm(origins[found] - centre, axis=1)
                                        - rho[found])))
    # And the bound is tight: robots on the rim touch obstacles near the region's edge.
    assert rim > worlds.radius - 0.1
