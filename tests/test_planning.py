"""Tests of the planning phase: the overlap penalty's gradient and the receding-horizon loop."""

import dataclasses as dc

import numpy as np
import pytest

import mdmp_drake.planning as mut
from mdmp_drake import scenes
from mdmp_drake.overlap import OverlapPenalty, overlap_world
from mdmp_drake.path import OVERLAP_RESOLUTION, path_overlaps, path_samples
from mdmp_drake.world import OBSTACLE, World, geometry_extent, joint_poses

#: Central finite differences with step 1e-6 m on smooth penetration depths: truncation error
#: ~h^2 and round-off ~1e-16/h, far below the tolerances.
FD_STEP = 1e-6
FD_RTOL = 1e-4
#: Absolute tolerance relative to the largest gradient entry. FCL's GJK/EPA places the witness
#: points of a penetrating Convex (polygon) pair to about 1e-4 of the contact's scale along the
#: contact tangent, which moves the rotational gradient n . (z x r) by that much.
FD_ATOL = 2e-4
#: Overlap samples are 1 cm apart along a straight pass; the deepest sample misses the closest
#: approach by at most 5 mm along the path, which changes the depth by s^2 / (2 (r + R)) < 1e-4 m
#: for the cases below; the planner's feasibility tolerance adds ~1e-5 m.
OVERLAP_ATOL = 5e-4


ROBOTS = {
    "disc": "[!Disc {radius: 0.2}]",
    "two_shapes": "[!Disc {radius: 0.15}, !Box {size: [0.6, 0.15], offset: [0.25, 0.1, 0.4]}]",
}
OBSTACLES = {
    "disc": "  - {name: o, pose: [0.1, 0.05, 0], geometry: [!Disc {radius: 0.3}]}",
    "box": "  - {name: o, pose: [0.1, 0.05, 0.3], geometry: [!Box {size: [0.5, 0.3]}]}",
    "polygon": ("  - {name: o, pose: [0.1, 0.05, 0.2], geometry: "
                "[!Polygon {vertices: [[-0.3, -0.2], [0.3, -0.25], [0.2, 0.3], [-0.25, 0.2]]}]}"),
}


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("obstacle", sorted(OBSTACLES))
def test_overlap_gradient_matches_finite_differences(robot, obstacle, make_scene):
    scene = make_scene(ROBOTS[robot], OBSTACLES[obstacle])
    world = World(scene, robot_copies=3, obstacle_pairs=False, robot_fixed_pairs=False)
    penalty = OverlapPenalty(scene, world)
    poses = np.array([[0.0, 0.0, 0.1], [0.15, -0.1, -0.5], [-0.1, 0.2, 1.2]])
    value, grad = penalty.value_and_gradient(poses)
    assert value > 0, "the test poses must overlap the obstacle"
    z = poses.reshape(-1)
    fd = np.zeros_like(z)
    for j in range(len(z)):
        e = np.zeros_like(z)
        e[j] = FD_STEP
        fp = penalty.value_and_gradient((z + e).reshape(-1, 3))[0]
        fm = penalty.value_and_gradient((z - e).reshape(-1, 3))[0]
        fd[j] = (fp - fm) / (2 * FD_STEP)
    np.testing.assert_allclose(grad, fd, rtol=FD_RTOL, atol=FD_ATOL * max(1.0, abs(fd).max()),
                               err_msg=f"robot={robot} obstacle={obstacle}")


def test_overlap_value_is_the_papers_md_squared(make_scene):
    # Disc robot r = 0.2 at the origin, disc obstacle R = 0.3 at 0.4: md = 0.4 - 0.5 = -0.1.
    scene = make_scene(ROBOTS["disc"],
                   "  - {name: o, pose: [0.4, 0, 0], geometry: [!Disc {radius: 0.3}], M: 7.0}")
    world = World(scene, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=False)
    value, _ = OverlapPenalty(scene, world).value_and_gradient(np.zeros((1, 3)))
    np.testing.assert_allclose(value, 7.0 * 0.1**2, rtol=1e-9)


def test_free_space_reaches_goal_with_no_overlap(make_scene):
    scene = make_scene(ROBOTS["disc"],
                   "  - {name: far, pose: [0, 0.8, 0], geometry: [!Disc {radius: 0.1}]}")
    p = mut.plan(scene)
    assert p.reached_goal, p.message
    assert p.sum_y == 0.0
    assert p.touched == 0
    assert np.hypot(*(p.trajectory[-1, :2] - np.array(scene.goal[:2]))) <= (
        scene.planner.goal_tolerance)


@pytest.mark.parametrize("e", [0.0, 0.15, -0.3])
def test_straight_pass_overlap_is_r_plus_R_minus_offset(e, make_scene):
    # Control limits force the dct robot straight ahead (C = T = 0, D >= 0), through a disc.
    r, R = 0.2, 0.3
    scene = make_scene(
        f"[!Disc {{radius: {r}}}]",
        f"  - {{name: o, pose: [0, {e}, 0], geometry: [!Disc {{radius: {R}}}]}}",
        limits="limits: {lower: [0, 0, 0], upper: [0.1, 0, 0]}")
    p = mut.plan(scene)
    assert p.reached_goal, p.message
    assert set(p.overlaps) == {"o"}
    np.testing.assert_allclose(p.overlaps["o"].y, r + R - abs(e), atol=OVERLAP_ATOL)
    # The push direction is perpendicular to the line, away from it.
    if e != 0:
        np.testing.assert_allclose(p.overlaps["o"].direction, [0, np.sign(e)], atol=1e-3)


def test_body_velocity_l_shaped_robot_reaches_goal(make_scene):
    scene = make_scene(
        "[!Box {size: [0.6, 0.15]}, !Box {size: [0.15, 0.4], offset: [-0.225, 0.125, 0]}]",
        "  - {name: o, pose: [0, 0.0, 0], geometry: [!Disc {radius: 0.25}]}",
        model="body_velocity", workspace="[-2.2, 2.2, -1.2, 1.2]")
    p = mut.plan(scene)
    assert p.reached_goal, p.message
    assert p.controls.shape == (len(p.trajectory) - 1, 3)


def test_step_cap_is_an_explicit_failure(make_scene):
    scene = make_scene(ROBOTS["disc"], "  []",
                   extra="planner: {max_steps: 5}")
    p = mut.plan(scene)
    assert not p.reached_goal
    assert p.status == "step_cap"
    assert "max_steps=5" in p.message
    assert len(p.trajectory) == 6


def test_unreachable_goal_fails_with_a_cause(make_scene):
    # A fixed wall closes the corridor: no displacement can free it, and the guide's grid
    # search proves it before any step is planned.
    scene = make_scene(
        ROBOTS["disc"],
        "  - {name: wall, mode: fixed, pose: [0, 0, 0], geometry: [!Box {size: [0.2, 2.0]}]}\n"
        "  - {name: o, pose: [-0.6, 0.5, 0], geometry: [!Disc {radius: 0.1}]}",
        extra="planner: {max_steps: 300}")
    p = mut.plan(scene, options=mut.PlanningOptions(stall_window=10))
    assert not p.reached_goal
    assert p.status == "stalled", p.message
    assert "the goal is unreachable: no route through the fixed geometry" in p.message
    assert len(p.trajectory) == 1


def test_higher_overlap_weight_gives_smaller_sum_y():
    # The paper's Fig. 1 b vs c on the IAS domain: a low overlap weight gives the shortest
    # path through the clutter, a high one a path that overlaps less.
    base = scenes.load("ias")
    low = dc.replace(base, weights=dc.replace(base.weights, M_i=1.0))
    high = dc.replace(base, weights=dc.replace(base.weights, M_i=100.0))
    p_low, p_high = mut.plan(low), mut.plan(high)
    assert p_low.reached_goal and p_high.reached_goal
    assert p_high.sum_y < p_low.sum_y, (p_low.sum_y, p_high.sum_y)
    # The shortest path is shorter.
    length = [np.sum(np.hypot(*np.diff(p.trajectory[:, :2], axis=0).T)) for p in (p_low, p_high)]
    assert length[0] < length[1], length


def test_program_is_reusable_and_exposes_the_mathematical_program(make_scene):
    scene = make_scene(ROBOTS["disc"],
                   "  - {name: o, pose: [0, 0, 0], geometry: [!Disc {radius: 0.3}]}")
    rhp = mut.RecedingHorizonProgram(scene)
    assert rhp.X.shape == (scene.planner.horizon + 1, 3)
    assert rhp.U.shape == (scene.planner.horizon, 3)
    # A user constraint: keep every knot at y >= 0.05.
    rhp.prog.AddBoundingBoxConstraint(0.05, np.inf, rhp.X[1:, 1])
    x0 = np.array(scene.start, float)
    rhp.set_initial_state(x0)
    res = rhp.solve(rhp.cold_guess(x0), "snopt", cold=True)
    ok, status, _ = rhp.usable(res, "snopt")
    assert ok, status
    assert np.all(res.GetSolution(rhp.X)[1:, 1] >= 0.05 - mut.FEASIBILITY_TOL)


def test_rotate_obstacle_penalty_gradient_on_a_face_contact(make_scene):
    # A disc robot pressing on the long face of a bar that can only rotate: the witness point on
    # the bar slides along the face with the robot, which is where the lever's gradient is exact.
    scene = make_scene(ROBOTS["disc"],
                   "  - {name: bar, mode: rotate, pose: [0.0, 0.0, 0.0], "
                   "geometry: [!Box {size: [1.0, 0.1]}]}")
    world = World(scene, robot_copies=2, obstacle_pairs=False, robot_fixed_pairs=False)
    penalty = OverlapPenalty(scene, world)
    poses = np.array([[0.25, 0.2, 0.0], [-0.3, -0.22, 0.4]])
    value, grad = penalty.value_and_gradient(poses)
    assert value > 0
    z = poses.reshape(-1)
    fd = np.zeros_like(z)
    for j in range(len(z)):
        e = np.zeros_like(z)
        e[j] = FD_STEP
        fd[j] = (penalty.value_and_gradient((z + e).reshape(-1, 3))[0]
                 - penalty.value_and_gradient((z - e).reshape(-1, 3))[0]) / (2 * FD_STEP)
    np.testing.assert_allclose(grad, fd, rtol=FD_RTOL, atol=FD_ATOL * abs(fd).max())
    # Measured as a rotation: depth / lever, the lever being the witness point's distance
    # from the pivot along the face.
    depth, lever = 0.2 + 0.05 - 0.2, 0.25
    np.testing.assert_allclose(
        OverlapPenalty(scene, World(scene, robot_copies=1, obstacle_pairs=False,
                                    robot_fixed_pairs=False)).value_and_gradient(
            poses[:1])[0], scene.weights.M_i * (depth / lever) ** 2, rtol=1e-6)


def test_overlap_world_with_welded_obstacles_gives_the_same_penalty(make_scene):
    # The planner's world welds every obstacle; fixed ones and the walls must stay out of it.
    scene = make_scene(ROBOTS["two_shapes"],
                       OBSTACLES["polygon"] + "\n"
                       "  - {name: f, mode: fixed, pose: [0.0, -0.35, 0], "
                       "geometry: [!Box {size: [0.6, 0.2]}]}")
    # The last two poses press into the fixed box and the -x wall.
    poses = np.array([[0.0, 0.0, 0.1], [0.15, -0.1, -0.5], [0.2, -0.45, 0.0], [-1.9, 0.5, 0.0]])
    joints = OverlapPenalty(scene, World(scene, robot_copies=4, obstacle_pairs=False,
                                         robot_fixed_pairs=False))
    welded = OverlapPenalty(scene, overlap_world(scene, 4))
    value, grad = joints.value_and_gradient(poses)
    assert value > 0
    v2, g2 = welded.value_and_gradient(poses)
    # The poses press into the fixed box and the wall too, yet the welded world's query reports
    # only the robot's pairs with movable obstacles, as the joint world does: the fixed pairs are
    # filtered in SceneGraph, not read and dropped.
    assert (len(welded.world.query_object.ComputeSignedDistancePairwiseClosestPoints(0.0))
            == len(joints.world.query_object.ComputeSignedDistancePairwiseClosestPoints(0.0)))
    # The same SceneGraph pairs on the same shapes at the same poses (the turned polygon is
    # welded where its joints put it): equal to the last bit, so SNOPT's plans are too.
    assert v2 == value
    np.testing.assert_array_equal(g2, grad)


def test_overlap_pairs_come_in_one_order_whatever_the_world_holds():
    # The pairs are sorted by (robot copy, robot shape, obstacle, obstacle shape), so the
    # penalty's sums do not depend on SceneGraph's order: a world holding only the obstacles
    # the copies touch gives the very same pairs, value and gradient (bit for bit) as a world
    # holding the whole scene.
    scene = scenes.load("ias")
    # Midway between the six closest pairs of obstacles: each copy touches several.
    c = np.array([ob.pose[:2] for ob in scene.obstacles], float)
    gap = np.linalg.norm(c[:, None] - c[None], axis=2) + np.diag(np.full(len(c), np.inf))
    a, b = np.unravel_index(np.argsort(gap, axis=None)[:12:2], gap.shape)
    poses = np.column_stack([(c[a] + c[b]) / 2, np.zeros(len(a))])
    full = OverlapPenalty(scene, overlap_world(scene, len(poses)))
    k, i, phi, _, _ = full.pairs(poses)
    touched = sorted(set(i.tolist()))
    assert len(touched) >= 4 and len(phi) > len(poses)
    assert np.all(np.diff(k * len(scene.obstacles) + i) >= 0)
    local = OverlapPenalty(scene, World(scene, robot_copies=len(poses), obstacle_pairs=False,
                                        robot_fixed_pairs=False, anchored=True,
                                        obstacles=touched[::-1],
                                        rest_poses=joint_poses(scene, touched)))
    # And a query that lists its pairs backwards changes nothing either.
    local.world.query_object = _Backwards(local.world.query_object)
    for a, b in zip(full.pairs(poses), local.pairs(poses), strict=True):
        np.testing.assert_array_equal(a, b)
    v_full, g_full = full.value_and_gradient(poses)
    v_local, g_local = local.value_and_gradient(poses)
    assert v_full == v_local > 0
    np.testing.assert_array_equal(g_full, g_local)


class _Backwards:
    """A SceneGraph query object whose pair list comes in reverse order."""

    def __init__(self, query_object):
        self._q = query_object

    def ComputeSignedDistancePairwiseClosestPoints(self, max_distance):
        return self._q.ComputeSignedDistancePairwiseClosestPoints(max_distance)[::-1]

    def ComputePointPairPenetration(self):  # a disc robot among discs and boxes
        return self._q.ComputePointPairPenetration()[::-1]


def test_local_overlap_worlds_give_the_penalty_of_the_whole_scene():
    # 300 discs: the planner's overlap world holds only those near the robot and is rebuilt as
    # it moves; on every query the penalty is the whole scene's, bit for bit, including a
    # query whose copies are spread over the whole room (a world about each copy).
    from mdmp_drake.generate import clutter_scene

    scene = clutter_scene(300, seed=1)
    L = scene.planner.horizon
    rhp = mut.RecedingHorizonProgram(scene)
    local = rhp.overlap.robot_pairs.local
    assert local is not None and rhp.overlap.world.obstacle_indices != list(range(300))
    full = OverlapPenalty(scene, overlap_world(scene, L))
    rng = np.random.default_rng(0)
    xmin, xmax, ymin, ymax = scene.workspace
    builds = local.builds
    for x in np.linspace(xmin + 0.5, xmax - 0.5, 12):
        start = np.array([x, rng.uniform(ymin + 0.5, ymax - 0.5)])
        # A horizon's knots: a random walk of steps up to the robot's reach.
        steps = rng.uniform(-1, 1, (L, 2)) * rhp._reach() / np.sqrt(2)
        poses = np.column_stack([start + np.cumsum(steps, axis=0), rng.uniform(-3, 3, L)])
        v, g = rhp.overlap.value_and_gradient(poses)
        assert rhp.overlap.world.robot_copies == L
        assert len(rhp.overlap.world.obstacle_indices) < 300 / 2
        v_full, g_full = full.value_and_gradient(poses)
        assert v == v_full
        np.testing.assert_array_equal(g, g_full)
    assert local.builds > builds + 5
    spread = np.column_stack([rng.uniform(xmin, xmax, L), rng.uniform(ymin, ymax, L),
                              np.zeros(L)])
    v, g = rhp.overlap.value_and_gradient(spread)
    v_full, g_full = full.value_and_gradient(spread)
    assert v == v_full > 0
    np.testing.assert_array_equal(g, g_full)
    assert len(local.centres) == L


def test_small_scenes_keep_one_overlap_world():
    rhp = mut.RecedingHorizonProgram(scenes.load("ias"))
    assert rhp.overlap.robot_pairs.local is None
    assert len(rhp.overlap.world.obstacle_indices) == len(rhp.scene.obstacles)


def test_path_samples_cover_every_segment_within_the_resolution():
    # Segments of 0.25 m, a turn of 0.3 rad with extent 0.5 (0.15 m of robot motion), a rest.
    T = np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.0], [0.25, 0.0, 0.3], [0.25, 0.0, 0.3]])
    s, P = path_samples(T, extent=0.5, resolution=0.1)
    # ceil(0.25 / 0.1) = 3, ceil(0.15 / 0.1) = 2, and one sample for the rest.
    np.testing.assert_allclose(s, [0, 1 / 3, 2 / 3, 1, 1.5, 2, 3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(P[[0, 3, 5, 6]], T, rtol=0, atol=1e-15)
    step = np.hypot(*np.diff(P[:, :2], axis=0).T) + 0.5 * np.abs(np.diff(P[:, 2]))
    assert np.all(step <= 0.1 + 1e-15)


def _overlaps_one_sample_at_a_time(scene, trajectory):
    """Reference: the deepest overlap per obstacle, one query per path sample."""
    world = World(scene, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=False)
    S, P = path_samples(trajectory, geometry_extent(scene.robot.geometry), OVERLAP_RESOLUTION)
    best = {}
    for s, pose in zip(S, P, strict=True):
        world.set_robot_pose(pose)
        for c in world.robot_contacts(0.0):
            name = scene.obstacles[c.b.index].name
            if c.b.kind == OBSTACLE and c.distance < best.get(name, (0.0,))[0]:
                best[name] = (c.distance, s, c.normal)
    return best


@pytest.mark.parametrize("solver", ["snopt", "rti"])
def test_path_overlaps_in_batches_equal_one_sample_at_a_time(solver):
    # The planner's own overlap world (welded, for rti as for SNOPT) and a world of the
    # obstacles near the path read the executed path's samples in batches of robot copies.
    scene = scenes.load("ias")
    rhp = mut.RecedingHorizonProgram(scene, options=mut.PlanningOptions(solver=solver))
    T = np.linspace([-3.0, 0.2, 0.0], [3.0, -0.4, 0.5], 40)
    expected = _overlaps_one_sample_at_a_time(scene, T)
    assert len(expected) >= 3, "the test path must cross several obstacles"
    for pairs in (rhp.overlap.robot_pairs, None):
        got = path_overlaps(scene, T, pairs=pairs)
        assert set(got) == set(expected)
        for name, (phi, s, normal) in expected.items():
            # The same SceneGraph pairs on the same shapes: equal to round-off.
            np.testing.assert_allclose(got[name].depth, -phi, rtol=1e-12)
            assert got[name].s == s
            np.testing.assert_allclose(got[name].direction, normal, atol=1e-12)
