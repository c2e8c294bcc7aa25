"""The planar obstacle mode: displacement (dx, dy, dtheta), the turn about the pivot then the
shift, cost c_i (|(dx, dy)| + rho_i |dtheta|), through every stage of a solve."""

import dataclasses as dc
import math

import numpy as np
import pytest

from mdmp_drake import geometry, scenes
from mdmp_drake.active import ActiveSet
from mdmp_drake.generate import clutter_scene
from mdmp_drake.overlap import OverlapPenalty
from mdmp_drake.pipeline import solve
from mdmp_drake.polish_program import OBSTACLE_MARGIN, POLISH_SLACK
from mdmp_drake.refinement import _planar_candidates
from mdmp_drake.result import Result
from mdmp_drake.verify import BAD_INPUT, verify
from mdmp_drake.world import FIXED, OBSTACLE, World, planar_transform, shape_pose

#: The bar of the analytic case: length, width, tilt (rad), rho (m per rad); the robot's radius.
BAR_L, BAR_W, TILT, RHO, ROBOT_R = 1.0, 0.1, 0.3, 0.2, 0.2
#: Relative gap to the analytic optimum allowed of the polished plan (the issue's 1%).
OPTIMUM_RTOL = 0.01
#: Agreement of poses computed two ways (Drake's transforms against the helpers), in m or rad:
#: both are a few floating-point operations on numbers of order 1.
POSE_ATOL = 1e-12
#: Finite-difference step (m, rad) and tolerances of the overlap gradient check, as in
#: test_planning: the penalty is piecewise smooth, and central differences of step 1e-6 on
#: values of order 1 agree to about 1e-6 relative.
FD_STEP, FD_RTOL, FD_ATOL = 1e-6, 1e-4, 1e-6
#: The refinement's largest required clearance, as in test_active (m).
CLEARANCE = 0.0022


def _bar_scene(make_scene, mode: str, rho: str = f", rho: {RHO}"):
    """The dct robot (radius 0.2) forced straight along y = 0 through a bar centred on the path,
    tilted TILT; ``mode`` is the bar's."""
    extra = rho if mode == "planar" else ""
    return make_scene(f"[!Disc {{radius: {ROBOT_R}}}]",
                      f"  - {{name: bar, mode: {mode}, pose: [0, 0, {TILT}]{extra}, "
                      f"geometry: [!Box {{size: [{BAR_L}, {BAR_W}]}}]}}",
                      name="bar_across", limits="limits: {lower: [0, 0, 0], upper: [0.1, 0, 0]}",
                      workspace="[-2, 2, -1.5, 1.5]", check_geometry=True)


def test_displaced_pose_is_the_turn_about_the_pivot_then_the_shift():
    ob = dc.replace(scenes.load("planar_bar").obstacles[0], pose=[0.3, -0.2, 0.4])
    d = [0.05, -0.1, 0.7]
    pose = geometry.displaced_pose(ob, d)
    point = np.array([0.45, 0.03])  # a point of the bar in its own frame
    before = geometry.rotation_2d(ob.pose[2]) @ point + ob.pose[:2]
    pivot = np.asarray(ob.pose[:2])
    turned = geometry.rotation_2d(d[2]) @ (before - pivot) + pivot
    np.testing.assert_allclose(geometry.rotation_2d(pose[2]) @ point + pose[:2],
                               turned + d[:2], atol=POSE_ATOL)
    assert geometry.zero_displacement("planar") == [0.0, 0.0, 0.0]
    assert geometry.displacement_size(ob, d) == pytest.approx(math.hypot(0.05, 0.1) + 0.2 * 0.7)


def test_default_rho_is_the_circumradius_about_the_pivot():
    ob = dc.replace(scenes.load("planar_bar").obstacles[0], rho=None)
    assert geometry.rotation_length(ob) == pytest.approx(math.hypot(BAR_L / 2, BAR_W / 2))
    # A rotate obstacle's cost stays in radians.
    assert geometry.rotation_length(dc.replace(ob, mode="rotate")) == 1.0


def test_world_holds_a_planar_obstacle_on_three_joints():
    scene = scenes.load("planar_bar")
    world = World(scene, robot_copies=1)
    assert len(world.obstacle_q_indices(0)) == 3
    d = [0.1, -0.05, 0.6]
    world.set_displacement(0, d)
    pose = geometry.displaced_pose(scene.obstacles[0], d)
    np.testing.assert_allclose(world.obstacle_pose(0), pose, atol=POSE_ATOL)
    gid = world.geometry_ids(OBSTACLE, 0)[0]
    X = world.query_object.GetPoseInWorld(gid)
    expected = planar_transform(pose).multiply(shape_pose(scene.obstacles[0].geometry[0]))
    np.testing.assert_allclose(X.GetAsMatrix4(), expected.GetAsMatrix4(), atol=POSE_ATOL)


def test_active_set_holds_what_planar_obstacles_reach():
    """Random walks of planar members' (dx, dy, dtheta), the set re-grown after each: no pair
    with an obstacle outside the set comes within the clearance (a turn about the pivot stays
    inside the circumradius the set reasons with; the shift moves it)."""
    base = clutter_scene(100, seed=2)
    scene = dc.replace(base, obstacles=[dc.replace(o, mode="planar") for o in base.obstacles])
    traj = np.linspace(scene.start, scene.goal, 40)
    active = ActiveSet(scene, traj, clearance=CLEARANCE, margin=0.05, full_fraction=1.0)
    rng = np.random.default_rng(0)
    disp: dict[int, np.ndarray] = {}
    for _ in range(3):
        for i in rng.choice(sorted(active.members), size=5, replace=False):
            disp[int(i)] = disp.get(int(i), np.zeros(3)) + rng.normal(0, [0.3, 0.3, 1.0])
        active.grow(disp)
        assert all(active.covers(i, d) for i, d in disp.items())
        world = World(scene, robot_copies=0, obstacle_pairs=True, ghosts=traj,
                      ghost_capsules=True)
        world.set_displacements(disp)
        members = active.members
        assert [c for c in world.signed_distances(CLEARANCE)
                if any(o.kind in (OBSTACLE, FIXED) and o.index not in members
                       for o in (c.a, c.b))] == []
    assert len(active.members) < len(scene.obstacles)


def test_planar_candidates_spend_the_whole_budget_in_delta_turns():
    ob = scenes.load("planar_bar").obstacles[0]
    y, delta = 0.3, 0.01
    cands = _planar_candidates(ob, y, [0.0, 1.0, 0.0], 32, np.random.default_rng(0), delta)
    turns = {round(c[2] / delta) for c in cands}
    assert 0 in turns and len(turns) > 3
    for c in cands:
        assert geometry.displacement_size(ob, c) == pytest.approx(y)
        assert abs(c[2] / delta - round(c[2] / delta)) < 1e-9 and abs(c[2]) <= math.pi
    # The push's shift comes first.
    np.testing.assert_allclose(cands[0][2], 0.0)
    assert cands[0][1] > 0.9 * y


def test_overlap_penalty_of_a_planar_obstacle(make_scene):
    """With the default rho (no smaller than any lever) the penalty is the translate one; with
    a small rho it is the cheaper turn's md rho / lever, with an exact gradient."""
    bar = "geometry: [!Box {size: [1.0, 0.1]}]"
    obstacles = {m: f"  - {{name: bar, mode: {m}, pose: [0, 0, 0], {bar}}}"
                 for m in ("translate", "planar")}
    obstacles["cheap_turn"] = f"  - {{name: bar, mode: planar, pose: [0, 0, 0], rho: 0.1, {bar}}}"
    poses = np.array([[0.3, 0.2, 0.0], [-0.35, -0.22, 0.4]])
    values, grads = {}, {}
    for key, text in obstacles.items():
        scene = make_scene("[!Disc {radius: 0.2}]", text)
        penalty = OverlapPenalty(scene, World(scene, robot_copies=2, obstacle_pairs=False,
                                              robot_fixed_pairs=False))
        values[key], grads[key] = penalty.value_and_gradient(poses)
        z = poses.reshape(-1)
        fd = np.array([(penalty.value_and_gradient((z + e).reshape(-1, 3))[0]
                        - penalty.value_and_gradient((z - e).reshape(-1, 3))[0]) / (2 * FD_STEP)
                       for e in np.eye(len(z)) * FD_STEP])
        np.testing.assert_allclose(grads[key], fd, rtol=FD_RTOL, atol=FD_ATOL * abs(fd).max(),
                                   err_msg=key)
    assert values["translate"] > 0
    np.testing.assert_allclose(values["planar"], values["translate"], rtol=1e-12)
    assert values["cheap_turn"] < values["translate"]


def test_bar_turns_and_slides_to_its_analytic_optimum(make_scene):
    """The bar is centred on the straight path: no turn alone clears it. A translation lifts it
    by r + (L/2) sin(tilt) + (w/2) cos(tilt); the planar optimum turns it level (cost rho tilt)
    and lifts it by r + w/2, since the lift a turn buys, (L/2) sin, is concave in the angle: the
    cheapest clearing is at an end of the turn, level or none."""
    margin = OBSTACLE_MARGIN + POLISH_SLACK
    optimum = RHO * TILT + ROBOT_R + BAR_W / 2 + margin
    translate_optimum = (ROBOT_R + BAR_L / 2 * math.sin(TILT) + BAR_W / 2 * math.cos(TILT)
                         + margin)
    assert optimum < translate_optimum
    scene = _bar_scene(make_scene, "planar")
    result = solve(scene)
    assert result.status == "feasible", result.message
    assert verify(scene, result.trajectory, result.displacements()).feasible
    assert result.sum_d == pytest.approx(optimum, rel=OPTIMUM_RTOL)
    dx, dy, dtheta = result.obstacles[0].displacement
    assert dtheta == pytest.approx(-TILT, abs=OPTIMUM_RTOL)  # level
    assert abs(dy) == pytest.approx(ROBOT_R + BAR_W / 2 + margin, rel=OPTIMUM_RTOL)
    assert abs(dx) < OPTIMUM_RTOL * optimum  # sliding along the path buys nothing
    translated = solve(_bar_scene(make_scene, "translate"))
    assert translated.status == "feasible", translated.message
    assert translated.sum_d == pytest.approx(translate_optimum, rel=OPTIMUM_RTOL)
    assert result.sum_d < translated.sum_d


@pytest.mark.slow
def test_planar_bar_is_cheaper_than_either_mode_alone():
    """The bundled planar_bar: planar feasible and verified; as a translate obstacle it costs
    more; as a rotate obstacle no turn clears the corridor (the level bar leaves 0.39 m on each
    side of a 0.4 m robot), so it ends without a feasible plan."""
    scene = scenes.load("planar_bar")
    planar = solve(scene)
    assert planar.status == "feasible", planar.message
    assert verify(scene, planar.trajectory, planar.displacements()).feasible
    alone = {m: solve(dc.replace(scene, obstacles=[dc.replace(scene.obstacles[0], mode=m,
                                                              rho=None)]))
             for m in ("translate", "rotate")}
    assert alone["translate"].status == "feasible", alone["translate"].message
    assert planar.sum_d <= alone["translate"].sum_d
    assert alone["rotate"].status != "feasible"


def test_verifier_rejects_a_colliding_planar_displacement():
    scene = scenes.load("planar_bar")
    traj = np.array([scene.start, [0.0, 0.0, 0.0], scene.goal], float)
    # Turned level but not lifted, the bar still lies across the path.
    report = verify(scene, traj, {"bar": [0.0, 0.0, -0.3]})
    assert not report.feasible
    assert any("bar" in v.obstacles for v in report.violations)
    # Turned level and lifted clear of the robot (r 0.2, half width 0.05): feasible.
    assert verify(scene, traj, {"bar": [0.0, 0.26, -0.3]}).feasible
    # A translation's form is not a planar displacement.
    bad = verify(scene, traj, {"bar": [0.0, 0.26]})
    assert not bad.feasible
    named = [v for v in bad.violations if v.kind == BAD_INPUT]
    assert len(named) == 1 and "[dx, dy, dtheta]" in named[0].message


@pytest.fixture(scope="module")
def solved_bar():
    """planar_bar solved without the joint polish (the displacement polish on the planned
    path)."""
    scene = scenes.load("planar_bar")
    scene = dc.replace(scene, refinement=dc.replace(scene.refinement, joint=False))
    result = solve(scene)
    assert result.status == "feasible", result.message
    return scene, result


def test_result_of_a_planar_obstacle_round_trips(solved_bar, tmp_path):
    scene, result = solved_bar
    back = Result.load(result.save(tmp_path / "result.json"))
    ob = back.obstacles[0]
    assert ob.mode == "planar" and len(ob.displacement) == 3
    assert ob.d == pytest.approx(geometry.displacement_size(scene.obstacles[0], ob.displacement))
    assert back.sum_d == pytest.approx(ob.d)
    np.testing.assert_allclose(ob.pose, geometry.displaced_pose(scene.obstacles[0],
                                                                ob.displacement))


def test_figures_and_meshcat_draw_the_turned_bar(solved_bar):
    from mdmp_drake.visualization import PlanView, make_meshcat, plot_plan
    from mdmp_drake.visualization.figures import shape_patch

    scene, result = solved_bar
    bar, pose = scene.obstacles[0], result.obstacles[0].pose
    expected = shape_patch(bar.geometry[0], pose).get_xy()
    fig = plot_plan(scene, result)
    drawn = [np.asarray(p.get_xy()) for p in fig.axes[0].patches
             if isinstance(p, type(shape_patch(bar.geometry[0], pose)))]
    assert any(xy.shape == expected.shape and np.allclose(xy, expected, atol=POSE_ATOL)
               for xy in drawn)
    view = PlanView(scene, make_meshcat())
    view.show(result)
    np.testing.assert_allclose(view.displaced.obstacle_pose(0), pose, atol=POSE_ATOL)
    np.testing.assert_allclose(view.original.obstacle_pose(0), bar.pose, atol=POSE_ATOL)
    assert view.show_samples(result) > 0
