"""Tests of the SNOPT step's overlap cost: the same numbers through its cheaper paths."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from mdmp_drake import scenes
from mdmp_drake.overlap import OverlapPenalty
from mdmp_drake.planning import PlanningOptions, RecedingHorizonProgram
from mdmp_drake.world import World


def _copies_near_obstacles(scene, n: int, seed: int) -> np.ndarray:
    """n robot poses around the movable obstacles (most of them penetrate one)."""
    rng = np.random.default_rng(seed)
    centres = np.array([o.pose for o in scene.obstacles if o.mode != "fixed"], float)
    poses = centres[rng.integers(len(centres), size=n)]
    return poses + rng.normal(0.0, [0.2, 0.2, 3.0], poses.shape)


def test_sphere_witness_points_equal_the_read_ones_to_the_last_bit():
    # ias: a disc robot among discs, boxes and convex crates. The witness points of the disc
    # and box pairs follow from the normal (not read); the crates' are read. Either way the
    # pairs are those of reading every witness point, bit for bit.
    rhp = RecedingHorizonProgram(scenes.load("ias"), options=PlanningOptions(solver="snopt"))
    pairs = rhp.overlap.robot_pairs
    assert pairs._spheres is not None and pairs._radius is None and any(pairs._unknown)
    unknown = {i for i, o in enumerate(rhp.scene.obstacles)
               if any(type(g).__name__ == "Polygon" for g in o.geometry)}
    computed = read = 0
    for seed in range(20):
        poses = _copies_near_obstacles(rhp.scene, rhp.L, seed)
        fast = pairs.pairs(poses)
        spheres, pairs._spheres = pairs._spheres, None
        try:
            slow = pairs.pairs(poses)
        finally:
            pairs._spheres = spheres
        for a, b in zip(fast, slow, strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        hit = np.isin(fast[1], list(unknown))
        read += int(hit.sum())
        computed += int((~hit).sum())
    assert read > 5 and computed > 50, "both kinds of pairs must be compared"


@pytest.mark.parametrize("name", ["ias", "rotate_bar"])
def test_unit_seed_gives_the_chain_rule_gradient_bit_for_bit(name):
    # Drake's SNOPT and IPOPT seed a cost's variables with the unit gradient: returning the
    # cost's own gradient then equals the chain rule through the seed, to the last bit (a
    # rotate obstacle's lever terms included).
    rhp = RecedingHorizonProgram(scenes.load(name), options=PlanningOptions(solver="snopt"))
    penalty = rhp.overlap
    for seed in range(5):
        z = InitializeAutoDiff(_copies_near_obstacles(rhp.scene, rhp.L, seed).reshape(-1))
        chain = penalty(z)
        with penalty.unit_seeded():
            unit = penalty(z)
        assert not penalty.unit_seed
        assert unit.value() == chain.value() > 0.0
        assert np.array_equal(unit.derivatives(), chain.derivatives())


def test_a_scaled_seed_keeps_the_chain_rule():
    # Another seed (a scaled variable, say) goes through the chain rule: outside the planner's
    # own solves, and within them when the program scales a variable.
    rhp = RecedingHorizonProgram(scenes.load("ias"), options=PlanningOptions(solver="snopt"))
    penalty = rhp.overlap
    poses = _copies_near_obstacles(rhp.scene, rhp.L, 0).reshape(-1)
    seed = np.diag(np.linspace(0.5, 2.0, len(poses)))
    z = InitializeAutoDiff(poses, seed)
    got = penalty(z)
    expected = penalty.value_and_gradient(poses.reshape(-1, 3))[1] @ ExtractGradient(z)
    assert np.array_equal(got.derivatives(), expected)
    with rhp._unit_seeded("snopt"):
        assert penalty.unit_seed
    rhp.prog.SetVariableScaling(rhp.X[1, 0], 2.0)
    with rhp._unit_seeded("snopt"):
        assert not penalty.unit_seed
    with rhp._unit_seeded("ipopt"):  # Drake's IPOPT interface does not scale
        assert penalty.unit_seed


def test_a_repeated_point_reuses_the_last_query_and_nothing_else(make_scene):
    # SNOPT evaluates about one point a step twice: the second call returns the first's value
    # and gradient without a query; other poses, a displaced obstacle or a query elsewhere in
    # between (the world moved) give a fresh one, another scale reuses the query's pairs only.
    scene = make_scene("[!Disc {radius: 0.2}]",
                       "  - {name: o, pose: [0.1, 0.05, 0], geometry: [!Disc {radius: 0.3}]}")
    world = World(scene, robot_copies=2, obstacle_pairs=False, robot_fixed_pairs=False)
    penalty = OverlapPenalty(scene, world)
    rp = penalty.robot_pairs
    poses = np.array([[0.0, 0.0, 0.1], [0.15, -0.1, -0.5]])
    value, grad = penalty.value_and_gradient(poses)
    assert value > 0.0 and rp.queries == 1
    again = penalty.value_and_gradient(poses.copy())
    assert rp.queries == 1 and penalty.evaluations == 2
    assert again[0] == value and np.array_equal(again[1], grad)
    again[1][:] = 0.0  # the kept gradient is the caller's copy
    assert np.array_equal(penalty.value_and_gradient(poses)[1], grad) and rp.queries == 1
    moved_value = penalty.value_and_gradient(poses + 1e-3)[0]
    assert rp.queries == 2
    penalty.scale = 0.5  # the same pairs, every weight halved (exactly, in binary)
    assert penalty.value_and_gradient(poses + 1e-3)[0] == 0.5 * moved_value
    assert rp.queries == 2
    penalty.scale = 1.0
    assert penalty.value_and_gradient(poses)[0] == value and rp.queries == 3
    world.set_displacement(0, [0.05, 0.0])  # the obstacle moves towards the copies
    displaced = penalty.value_and_gradient(poses)[0]
    assert rp.queries == 4 and displaced != value
    rp.pairs(poses + 0.2)  # a query elsewhere leaves the world at other poses
    assert penalty.value_and_gradient(poses)[0] == displaced and rp.queries == 6


@pytest.mark.parametrize("name", ["ias", "sofa", "ias_lshape_short"])
def test_a_shifted_warm_start_reuses_the_last_query_bit_for_bit(name):
    # The first point of a step is the last plan shifted by one knot (the last knot doubled):
    # every copy's pose is one the last query had, and its pairs are that query's, bit for bit
    # the pairs of a fresh query (signed distance with convex crates, the penetration query of
    # discs among discs and boxes, a robot of two shapes).
    rhp = RecedingHorizonProgram(scenes.load(name), options=PlanningOptions(solver="snopt"))
    rp = rhp.overlap.robot_pairs
    reused = 0
    for seed in range(5):
        poses = _copies_near_obstacles(rhp.scene, rhp.L, seed)
        rp.pairs(poses)
        shifted = np.vstack([poses[1:], poses[-1:]])
        n = rp.queries
        got = rp.pairs(shifted)
        assert rp.queries == n, "the shifted poses must come from the last query"
        rp._kept = None
        fresh = rp.pairs(shifted)
        assert rp.queries == n + 1
        for a, b in zip(got, fresh, strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        reused += len(got[0])
    assert reused > 20
    rp.pairs(poses)
    moved = poses.copy()
    moved[3, 0] += 1e-12  # one copy's pose not among the last query's: a fresh query
    n = rp.queries
    rp.pairs(moved)
    assert rp.queries == n + 1
