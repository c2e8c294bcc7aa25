"""The polish's vectorised pair clearances (pair_clearance) on refinement worlds.

Values are checked against SceneGraph's signed distances for the pairs Drake computes in closed
form (sphere-sphere, sphere-capsule, sphere-box) and against the verifier's exact plane
distances for the rest; the Jacobian against central finite differences of the values.
"""

import dataclasses as dc

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Capsule, Convex, Sphere

import mdmp_drake.pair_clearance as mut
from mdmp_drake import scenes
from mdmp_drake.geometry import zero_displacement
from mdmp_drake.refinement import RefinementProgram
from mdmp_drake.world import OBSTACLE

#: Agreement (m) with SceneGraph's closed-form pairs (rounding of both).
SCENEGRAPH_ATOL = 1e-9
#: Agreement (m) with shapely's distances (rounding of both).
SHAPELY_ATOL = 1e-9
#: Central-difference step (m or rad) and agreement of the Jacobian (step^2 truncation plus
#: rounding of distances of order 1 m over the step).
FD_STEP = 1e-6
FD_ATOL = 1e-6


def _program(name: str, displacements: dict[str, list[float]]):
    scene = scenes.load(name)
    program = RefinementProgram(scene, np.array([scene.start, scene.goal], float))
    program.set_all(program.by_index(displacements))
    return program


def _pairs(program, free: list[int], distance: float):
    world = program.world
    out = []
    for r in world.query_object.ComputeSignedDistancePairwiseClosestPoints(distance):
        oa, ob = world.owners[r.id_A], world.owners[r.id_B]
        if oa.kind == OBSTACLE and oa.index in free:
            out.append((r.id_A, r.id_B, r.distance))
        elif ob.kind == OBSTACLE and ob.index in free:
            out.append((r.id_B, r.id_A, r.distance))
    return out


def _closed_form(world, gid_a, gid_b) -> bool:
    inspector = world.query_object.inspector()
    shapes = {type(inspector.GetShape(g)) for g in (gid_a, gid_b)}
    return Sphere in shapes and shapes <= {Sphere, Capsule, DrakeBox}


@pytest.fixture(scope="module")
def ias():
    program = _program("ias", {"bin5": [0.1, 0.3], "table1": [0.0, -0.05]})
    free = [program.index[n] for n in ("bin5", "table1", "chair1", "bin1", "crate1")]
    pairs = _pairs(program, free, 0.6)
    x0 = np.concatenate([program.world.q[program.world.obstacle_q_indices(i)] for i in free])
    return program, free, pairs, mut.PairClearance(program.world, free,
                                                   [(a, b) for a, b, _ in pairs]), x0


def test_values_match_scenegraph_closed_forms(ias):
    program, _free, pairs, clearance, x0 = ias
    got = clearance.evaluate(x0)[0]
    exact = [k for k, (a, b, _) in enumerate(pairs) if _closed_form(program.world, a, b)]
    assert len(exact) > 10
    want = np.array([pairs[k][2] for k in exact])
    np.testing.assert_allclose(got[exact], want, rtol=0, atol=SCENEGRAPH_ATOL)


def test_pairs_cover_ghosts_obstacles_and_walls(ias):
    program, _free, pairs, clearance, _ = ias
    kinds = {program.world.owners[b].kind for _, b, _ in pairs}
    assert {"ghost", "obstacle", "wall"} <= kinds
    assert len(clearance) == len(pairs)


def test_jacobian_matches_finite_differences(ias):
    _, _, _, clearance, x0 = ias
    _value, jac = clearance.evaluate(x0)
    fd = np.zeros_like(jac)
    for c in range(len(x0)):
        step = np.zeros(len(x0))
        step[c] = FD_STEP
        fd[:, c] = (clearance.evaluate(x0 + step)[0]
                    - clearance.evaluate(x0 - step)[0]) / (2 * FD_STEP)
    np.testing.assert_allclose(jac, fd, rtol=0, atol=FD_ATOL)
    assert np.abs(jac).max() > 0.5  # the clearances do depend on the free obstacles


def test_autodiff_call_carries_the_jacobian(ias):
    _, _, _, clearance, x0 = ias
    seed = np.random.default_rng(0).normal(size=(len(x0), 3))
    out = clearance(InitializeAutoDiff(x0, seed).ravel())
    value, jac = clearance.evaluate(x0)
    np.testing.assert_allclose(ExtractValue(out).ravel(), value, rtol=0, atol=0)
    np.testing.assert_allclose(ExtractGradient(out), jac @ seed, rtol=0, atol=1e-12)
    np.testing.assert_allclose(clearance(x0), value, rtol=0, atol=0)


def test_rotating_obstacles_match_scenegraph_and_finite_differences():
    program = _program("rotation_discs", {})
    free = [i for i, o in enumerate(program.scene.obstacles) if o.mode != "fixed"]
    pairs = _pairs(program, free, 1.0)
    clearance = mut.PairClearance(program.world, free, [(a, b) for a, b, _ in pairs])
    rng = np.random.default_rng(2)
    x0 = rng.uniform(-0.3, 0.3, clearance.nx)
    q = program.world.q.copy()
    q[[k for i in free for k in program.world.obstacle_q_indices(i)]] = x0
    program.world.set_q(q)
    qo = program.world.query_object
    exact = [k for k, (a, b, _) in enumerate(pairs) if _closed_form(program.world, a, b)]
    assert exact
    want = [qo.ComputeSignedDistancePairClosestPoints(pairs[k][0], pairs[k][1]).distance
            for k in exact]
    value, jac = clearance.evaluate(x0)
    np.testing.assert_allclose(value[exact], want, rtol=0, atol=SCENEGRAPH_ATOL)
    fd = np.column_stack([(clearance.evaluate(x0 + FD_STEP * e)[0]
                           - clearance.evaluate(x0 - FD_STEP * e)[0]) / (2 * FD_STEP)
                          for e in np.eye(len(x0))])
    np.testing.assert_allclose(jac, fd, rtol=0, atol=FD_ATOL)


def test_a_pair_must_start_on_a_free_obstacle(ias):
    program, free, pairs, _, _ = ias
    a, b = next((a, b) for a, b, _ in pairs if program.world.owners[b].kind != OBSTACLE)
    with pytest.raises(ValueError, match="free obstacle"):
        mut.PairClearance(program.world, free, [(b, a)])


def test_displacement_cost_matches_the_symbolic_terms():
    """One vectorised cost equals the sum of add_displacement_cost's terms, with gradients."""
    from pydrake.solvers import MathematicalProgram

    from mdmp_drake.polish_program import DisplacementCost, add_displacement_cost

    scene = scenes.load("planar_bar")
    scene = dc.replace(scene, obstacles=scene.obstacles + scenes.load("rotation_discs").obstacles
                       + scenes.load("one_obstacle").obstacles)
    movable = [i for i, o in enumerate(scene.obstacles) if o.mode != "fixed"]
    prog = MathematicalProgram()
    xs = [prog.NewContinuousVariables(len(zero_displacement(scene.obstacles[i].mode)))
          for i in movable]
    for i, x in zip(movable, xs, strict=True):
        add_displacement_cost(prog, scene, scene.obstacles[i], x)
    cost = DisplacementCost(scene, movable)
    x0 = np.random.default_rng(4).normal(scale=0.3, size=cost.nx)
    xa = InitializeAutoDiff(x0).ravel()
    want = sum(prog.EvalBinding(b, xa)[0] for b in prog.GetAllCosts())
    got = cost(xa)
    assert {o.mode for o in scene.obstacles} >= {"planar", "rotate", "translate"}
    np.testing.assert_allclose(got.value(), want.value(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.derivatives(), want.derivatives(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(cost(x0), want.value(), rtol=0, atol=1e-12)


def test_sparsity_pattern_holds_every_nonzero_of_the_jacobian(ias):
    _, _, _, clearance, x0 = ias
    jac = clearance.evaluate(x0)[1]
    mask = np.zeros(jac.shape, bool)
    rows, cols = np.array(clearance.sparsity()).T
    mask[rows, cols] = True
    assert not np.abs(jac[~mask]).any()
    assert mask.sum() < mask.size / 2  # each pair depends on one or two obstacles only


def test_swept_hulls_match_shapely():
    """Ghosts of a box robot are Convex prisms: their planar cores against shapely's distance
    between the obstacle and the hull of the swept piece's points (separated pairs)."""
    import shapely

    from mdmp_drake.world import swept_hulls

    program = _program("ias_lshape_short", {})
    free = [i for i, o in enumerate(program.scene.obstacles) if o.mode != "fixed"]
    pairs = [p for p in _pairs(program, free, 0.4)
             if program.world.owners[p[1]].kind == "ghost"
             and isinstance(program.world.query_object.inspector().GetShape(p[1]), Convex)]
    assert len(pairs) > 5
    clearance = mut.PairClearance(program.world, free, [(a, b) for a, b, _ in pairs])
    x0 = np.zeros(clearance.nx)
    got = clearance.evaluate(x0)[0]
    pieces = swept_hulls(program.scene.robot.geometry, program.ghost_poses)
    hulls = {(p.segment, p.shape): shapely.MultiPoint(p.points).convex_hull
             for p in pieces if p.points is not None}
    checked = 0
    for (a, b, _), value in zip(pairs, got, strict=True):
        oa, ob = program.world.owners[a], program.world.owners[b]
        ob_scene = program.scene.obstacles[oa.index]
        core, radius = mut.shape_core(ob_scene.geometry[oa.shape])
        pose = ob_scene.pose
        world_core = core @ np.array([[np.cos(pose[2]), -np.sin(pose[2])],
                                      [np.sin(pose[2]), np.cos(pose[2])]]).T + pose[:2]
        shape = (shapely.Point(world_core[0]) if len(world_core) == 1
                 else shapely.Polygon(world_core))
        want = shapely.distance(shape, hulls[(ob.index, ob.shape)]) - radius
        if want > 0:
            assert abs(value - want) < SHAPELY_ATOL, (value, want)
            checked += 1
    assert checked > 5


def test_welded_cores_are_kept_per_world_and_a_new_world_reads_its_own():
    # The cores of ghosts, fixed geometry and walls are read once per world: another polish
    # round on the same world reuses them (the very arrays), and a world on another path (new
    # ghosts, hence other cores under possibly equal geometry ids) reads its own.
    scene = scenes.load("ias_lshape_short")
    paths = [np.array([scene.start, scene.goal], float),
             np.array([scene.start, [1.0, 1.0, 0.5], scene.goal], float)]
    tables = []
    for path in paths:
        program = RefinementProgram(scene, path)
        free = sorted(program.movable)[:12]
        pairs = [(a, b) for a, b, _ in _pairs(program, free, 0.6)]
        first = mut.PairClearance(program.world, free, pairs)
        again = mut.PairClearance(program.world, free, pairs)
        np.testing.assert_array_equal(first.table.vertices, again.table.vertices)
        cached = mut._WELDED_CORES[program.world]
        assert cached and all(program.world.owners[g].kind in ("ghost", "fixed", "wall")
                              for g in cached)
        inspector, qo = program.world.query_object.inspector(), program.world.query_object
        for gid, (vertices, radius) in cached.items():  # each the world's own geometry
            want, want_r = mut.drake_core(inspector.GetShape(gid), qo.GetPoseInWorld(gid))
            np.testing.assert_array_equal(vertices, want)
            assert radius == want_r
        tables.append(first.table.vertices)
    assert tables[0].shape != tables[1].shape or not np.array_equal(*tables)
