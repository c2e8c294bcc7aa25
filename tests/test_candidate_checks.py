"""Tests for ``mdmp_drake.candidate_checks`` and the sampling that uses it: exact planar
distances of every piece kind, agreement with SceneGraph's closed-form pairs, and a
Sample-Displacement that does not depend on how much its world holds."""

import math

import numpy as np
import pytest
import shapely
from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Capsule, Sphere
from pydrake.math import RigidTransform, RotationMatrix

import mdmp_drake.candidate_checks as mut
from mdmp_drake import refinement
from mdmp_drake.generate import clutter_scene
from mdmp_drake.geometry import displaced_pose, rotation_2d
from mdmp_drake.path import path_overlaps
from mdmp_drake.scene import Box, Disc, Obstacle, Polygon

#: Distances here and shapely's are exact up to rounding of a few operations on unit-size
#: coordinates (m).
EXACT_ATOL = 1e-12
#: SceneGraph's closed forms (sphere-sphere, sphere-box, sphere-capsule) against ours: rounding
#: of differently ordered arithmetic on coordinates of a few meters (m).
SCENEGRAPH_ATOL = 1e-9
#: A clearance larger than any distance in these tests (m), so that every pair is "closer than
#: need" and the shortfall reads back as need - distance.
BIG = 100.0


def _distance(own_shape, pose, row: mut.Piece) -> float:
    rows = mut.PlanarRows([row], [BIG])
    count, total = rows.shortfalls([mut.shape_piece(own_shape)], np.array([pose], float),
                                   np.ones((1, 1), bool))
    assert count[0] == 1
    return BIG - float(total[0])


def _shapely_own(shape, pose):
    """(core geometry, radius) of a scene shape placed at pose."""
    R = rotation_2d(pose[2])
    x, y, th = shape.offset
    if isinstance(shape, Disc):
        return shapely.Point(R @ [x, y] + pose[:2]), shape.radius
    from mdmp_drake.geometry import shape_vertices
    v = (shape_vertices(shape) @ rotation_2d(th).T + [x, y]) @ R.T + pose[:2]
    return shapely.Polygon(v), 0.0


def _rows(rng):
    """A disc, a capsule and a turned box as SceneGraph shapes at world poses, their pieces,
    and their cores (geometry, radius) for shapely."""
    c = rng.uniform(-1, 1, 2)
    yaw = rng.uniform(-math.pi, math.pi)
    R_cap = RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeYRotation(math.pi / 2)
    cap = mut.drake_piece(Capsule(0.2, 0.8), RigidTransform(R_cap, [*c, 0.0]))
    ends = c + 0.4 * np.array([[-math.cos(yaw), -math.sin(yaw)], [math.cos(yaw), math.sin(yaw)]])
    box_pose = RigidTransform(RotationMatrix.MakeZRotation(yaw), [*c, 0.0])
    box = mut.drake_piece(DrakeBox(0.6, 0.3, 2.0), box_pose)
    corners = np.array([[-0.3, -0.15], [0.3, -0.15], [0.3, 0.15], [-0.3, 0.15]])
    return [
        (mut.drake_piece(Sphere(0.25), RigidTransform([*c, 0.0])), shapely.Point(c), 0.25),
        (cap, shapely.LineString(ends), 0.2),
        (box, shapely.Polygon(corners @ rotation_2d(yaw).T + c), 0.0),
    ]


OWN = [Disc(radius=0.3, offset=[0.1, 0.0, 0.0]), Box(size=[0.5, 0.2], offset=[0.0, 0.1, 0.4]),
       Polygon(vertices=[[0, 0], [0.4, 0], [0.1, 0.3]], offset=[0.0, 0.0, 0.0])]


@pytest.mark.parametrize("seed", range(4))
def test_separated_pairs_are_shapelys_distances(seed):
    rng = np.random.default_rng(seed)
    checked = 0
    for row, core, radius in _rows(rng):
        for shape in OWN:
            for _ in range(20):
                pose = np.array([*rng.uniform(-2.5, 2.5, 2), rng.uniform(-math.pi, math.pi)])
                own, own_r = _shapely_own(shape, pose)
                want = shapely.distance(own, core) - own_r - radius
                if shapely.distance(own, core) == 0.0:
                    continue  # penetration: below
                checked += 1
                got = _distance(shape, pose, row)
                assert abs(got - want) <= EXACT_ATOL, (type(shape).__name__, row.kind, got, want)
    assert checked > 120  # most random poses are apart


def test_penetration_depths_by_hand():
    # A disc of radius 0.3 whose centre lies 0.1 m beside a capsule's axis (radius 0.2).
    cap = mut.Piece(mut.SEGMENT, np.zeros(2), 0.2, np.array([[-1.0, 0.0], [1.0, 0.0]]))
    assert _distance(Disc(radius=0.3), [0.5, 0.1, 0.0], cap) == pytest.approx(
        0.1 - 0.5, abs=EXACT_ATOL)
    # Its centre on the axis's extension, 0.05 m beyond the end: apart by nothing, 0.45 deep.
    assert _distance(Disc(radius=0.3), [1.05, 0.0, 0.0], cap) == pytest.approx(
        0.05 - 0.5, abs=EXACT_ATOL)
    # Two unit squares overlapping by 0.25 m in x (and fully in y): depth 0.25.
    square = mut.Piece(mut.POLYGON, np.zeros(2), 0.0,
                       np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]))
    assert _distance(Box(size=[1.0, 1.0]), [0.75, 0.0, 0.0], square) == pytest.approx(
        -0.25, abs=EXACT_ATOL)
    # A disc centred inside the square, 0.1 m from its nearest edge: -(0.1 + r).
    assert _distance(Disc(radius=0.2), [0.4, 0.0, 0.0], square) == pytest.approx(
        -0.3, abs=EXACT_ATOL)
    # A box across a capsule: the box's half-height 0.1 plus the capsule radius 0.2 deep.
    assert _distance(Box(size=[0.3, 0.2]), [0.0, 0.0, 0.0], cap) == pytest.approx(
        -0.3, abs=EXACT_ATOL)


def _straight_program(n: int):
    scene = clutter_scene(n, seed=0)
    traj = np.linspace(scene.start, scene.goal, 61)
    return scene, traj, refinement.RefinementProgram(scene, traj)


def test_candidate_checks_agree_with_scenegraph_on_discs():
    scene, _, program = _straight_program(35)
    rng = np.random.default_rng(3)
    compared = conflicted = 0
    movable = list(program.movable)  # (the set may grow as the obstacles reach out)
    for i in movable:
        ob = scene.obstacles[i]
        cands = [rng.uniform(-0.4, 0.4, 2) for _ in range(8)]
        program.reach(i, 0.6)
        count, total = program.candidate_shortfalls(i, refinement.candidate_poses(ob, cands))
        for k, cand in enumerate(cands):
            program.set(i, cand)
            left = program.conflicts_of(i)
            assert count[k] == len(left), (ob.name, cand)
            assert total[k] == pytest.approx(sum(s for _, _, s in left), abs=SCENEGRAPH_ATOL)
            compared += 1
            conflicted += bool(left)
        program.set(i, np.zeros(2))
    assert compared == 8 * len(movable) and 0 < conflicted < compared


@pytest.mark.parametrize("mode, d", [("translate", [0.3, -0.2]), ("rotate", [0.7]),
                                     ("planar", [0.1, 0.2, -0.3])])
def test_candidate_poses_are_displaced_poses_to_the_last_bit(mode, d):
    ob = Obstacle(name="o", mode=mode, pose=[0.1, -0.7, 0.3], geometry=[Disc(radius=0.2)])
    rng = np.random.default_rng(0)
    cands = [np.asarray(d) * rng.uniform(0.1, 3.0) for _ in range(5)]
    got = refinement.candidate_poses(ob, cands)
    want = np.array([displaced_pose(ob, c) for c in cands])
    np.testing.assert_array_equal(got, want)


def test_sampling_does_not_depend_on_the_reserve_its_world_holds(monkeypatch):
    scene, traj, _ = _straight_program(300)
    overlaps = path_overlaps(scene, traj)

    def run():
        program = refinement.RefinementProgram(scene, traj)
        r = refinement.sample_displacement(program, overlaps, delta=0.01, samples=32,
                                           max_increments=400, seed=0)
        held = program._held.copy()
        return program, r, held

    wide_program, wide, wide_held = run()
    monkeypatch.setattr(refinement, "SAMPLING_RESERVE", 0.0)
    none_program, none, none_held = run()
    assert wide.success and wide.increments > 50
    assert none.increments == wide.increments and none.samples == wide.samples
    assert {n: d.tolist() for n, d in none.displacements.items()} == {
        n: d.tolist() for n, d in wide.displacements.items()}
    assert wide_program.active.members == none_program.active.members
    assert wide_held >= wide_program.active.members and none_held == none_program.active.members
    assert wide_program.builds < none_program.builds
    # Out of the sampling, the world holds the active set alone (the polishes' plants).
    assert set(wide_program.world.obstacle_indices) == wide_program.active.members


def test_shortfalls_are_those_of_exact_distances_to_the_last_bit():
    # Pairs that the separating axes show clear skip the exact distance: the counts and the
    # shortfalls stay those of every pair's exact distance, bit for bit.
    rng = np.random.default_rng(5)
    pieces, need = [], []
    for _ in range(40):
        for row, _, _ in _rows(rng):
            pieces.append(row)
            need.append(rng.uniform(0.0, 0.3))
    rows = mut.PlanarRows(pieces, np.array(need))
    own = [mut.shape_piece(s) for s in OWN]
    poses = np.column_stack([rng.uniform(-2, 2, (30, 2)), rng.uniform(-math.pi, math.pi, 30)])
    near = rng.uniform(size=(30, len(pieces))) < 0.7
    count, total = rows.shortfalls(own, poses, near)
    want_count, want_total = np.zeros(30, int), np.zeros(30)
    rot = mut.rotations(poses[:, 2])
    for kind, (idx, centres, polys) in rows.placed().items():
        at, of = np.nonzero(near[:, idx])
        for piece in own:  # every pair's exact distance (no threshold), in the same order
            placed = mut._place(piece, rot, poses[:, :2])
            dist = mut._distances(piece, placed, at, kind, centres[of],
                                  None if polys is None else polys.take(of),
                                  np.full(len(at), np.inf)) - rows.radius[idx[of]]
            short = rows.need[idx[of]] - dist
            np.add.at(want_total, at, np.where(short > 0.0, short, 0.0))
            np.add.at(want_count, at, short > 0.0)
    assert 0 < count.sum() < near.sum()  # some pairs short, most not
    np.testing.assert_array_equal(count, want_count)
    np.testing.assert_array_equal(total, want_total)
