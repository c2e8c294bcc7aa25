"""Tests of the real-time-iteration step (Gauss-Newton QPs) against SNOPT and known optima."""

import dataclasses as dc
import math
import types

import numpy as np
import pytest
from mdmp_drake.systems import RobotParams, discrete_step_expressions, make_robot, step
from pydrake.math import cos, sin
from pydrake.symbolic import Jacobian

import mdmp_drake.rti as mut
from mdmp_drake import scenes, solve
from mdmp_drake.loader import load_scene_string
from mdmp_drake.path import OVERLAP_RESOLUTION
from mdmp_drake.planning import PlanningOptions, RecedingHorizonProgram, plan
from mdmp_drake.scene import Disc
from mdmp_drake.testing import Unicycle_

#: The overlap samples are 1 cm apart along the straight pass: the deepest one misses the
#: closest approach by at most 5 mm, which changes the depth by s^2 / (2 (r + R)) < 1e-4 m; the
#: issue's bound for the planner is 1e-3 m.
SUM_Y_ATOL = 1e-3
#: The displacement polish stops OBSTACLE_MARGIN (2e-4 m) from the path per obstacle; 1e-3 per
#: obstacle bounds it with room (as in test_refinement).
SUM_D_ATOL = 2e-3
#: The compiled step and Jacobians evaluate the same arithmetic as Drake's Expressions; only
#: the order of floating-point operations may differ.
EVAL_ATOL = 1e-12
RTI = PlanningOptions(solver="rti")


def _pass_one_disc(e: float, r: float = 0.2, R: float = 0.3):
    """The bundled one-obstacle scene with the dct robot forced straight ahead (C = T = 0,
    D >= 0) past a disc of radius R whose centre is e off the line."""
    base = scenes.load("one_obstacle")
    robot = dc.replace(base.robot, geometry=[Disc(radius=r)], limits=dc.replace(
        base.robot.limits, lower=[0.0, 0.0, 0.0], upper=[0.1, 0.0, 0.0]))
    crate = dc.replace(base.obstacles[0], pose=[0.0, e, 0.0], geometry=[Disc(radius=R)])
    return dc.replace(base, robot=robot, obstacles=[crate], workspace=[-2.0, 2.0, -1.5, 1.5])


def _rti_steps(p) -> int:
    return sum(s.solver == "rti" for s in p.steps)


@pytest.mark.parametrize("model", ["dct", "body_velocity", "point"])
def test_compiled_step_and_jacobians_match_the_system(model):
    system = make_robot(model, RobotParams(time_step=0.1))
    dyn = mut.StepDynamics(system)
    rng = np.random.default_rng(3)
    U = rng.uniform(-0.2, 0.2, size=(6, system.num_inputs()))
    X = dyn.rollout(np.array([0.1, -0.2, 0.4]), U)
    for k in range(len(U)):
        np.testing.assert_allclose(X[k + 1], step(system, X[k], U[k]), rtol=0, atol=EVAL_ATOL)
    A, B = dyn.jacobians(X, U)
    xs, us, f = discrete_step_expressions(system)
    J = np.hstack([Jacobian(f, xs), Jacobian(f, us)])
    for k in range(len(U)):
        env = dict(zip(xs, X[k], strict=True)) | dict(zip(us, U[k], strict=True))
        expected = np.array([[e.Evaluate(env) for e in row] for row in J])
        np.testing.assert_allclose(np.hstack([A[k], B[k]]), expected, rtol=0, atol=EVAL_ATOL)
    # The condensed sensitivities are those of the rollout (finite differences, step 1e-6:
    # the dynamics are smooth, truncation ~1e-12, round-off ~1e-10).
    G = dyn.condense(A, B)
    h, j = 1e-6, 4
    e = np.zeros(U.size)
    e[j] = h
    fd = (dyn.rollout(X[0], (U.reshape(-1) + e).reshape(U.shape))
          - dyn.rollout(X[0], (U.reshape(-1) - e).reshape(U.shape)))[1:] / (2 * h)
    np.testing.assert_allclose(G[:, :, j], fd, rtol=0, atol=1e-6)


def test_a_repeated_subexpression_is_evaluated_once():
    # The compiled step evaluates each shared subexpression once (the dct step's Jacobian has
    # each of its four sines and cosines three times), with the values of the expressions.
    from pydrake.symbolic import Variable

    x, y = Variable("x"), Variable("y")
    calls = []

    def counted(v):
        calls.append(v)
        return math.cos(v)

    ns = types.SimpleNamespace(**vars(mut._SCALAR))
    ns.cos = counted
    f = mut._compile([cos(x + 1.0) * y, cos(x + 1.0) + y, sin(x)], [x, y], ns)
    values = f(0.3, 2.0)
    assert len(calls) == 1
    assert values == (math.cos(1.3) * 2.0, math.cos(1.3) + 2.0, math.sin(0.3))


@pytest.mark.parametrize("e", [0.0, 0.15, -0.3])
def test_straight_pass_overlap_is_r_plus_R_minus_offset_like_snopt(e):
    r, R = 0.2, 0.3
    scene = _pass_one_disc(e, r, R)
    p = plan(scene, options=RTI)
    assert p.reached_goal, p.message
    assert _rti_steps(p) == len(p.steps), [s.attempts for s in p.steps if s.solver != "rti"]
    assert set(p.overlaps) == {"crate"}
    np.testing.assert_allclose(p.overlaps["crate"].y, r + R - abs(e), rtol=0, atol=SUM_Y_ATOL)
    snopt = plan(scene, options=PlanningOptions(solver="snopt"))
    np.testing.assert_allclose(p.sum_y, snopt.sum_y, rtol=0, atol=SUM_Y_ATOL)
    if e != 0:
        # The deepest sample lies within half a sample spacing s/2 of x = 0, where the normal
        # between the centres tilts by at most (s/2) / |e|.
        tilt = OVERLAP_RESOLUTION / 2 / abs(e)
        np.testing.assert_allclose(p.overlaps["crate"].direction, [0, np.sign(e)], atol=tilt)


def test_two_side_by_side_gets_the_enumerated_optimum():
    # Forced along y = 0 between the bins (as in test_refinement): each bin goes away from the
    # path by (r + R) - |y_i|, towards its wall, if it fits there; enumerate the sides.
    base = scenes.load("two_side_by_side")
    robot = dc.replace(base.robot, limits=dc.replace(base.robot.limits, lower=[0.0, 0.0, 0.0],
                                                     upper=[0.1, 0.0, 0.0]))
    scene = dc.replace(base, robot=robot)
    r = scene.robot.geometry[0].radius
    ymin, ymax = scene.workspace[2], scene.workspace[3]
    options = []
    for signs in ((-1, 1), (1, -1), (1, 1), (-1, -1)):
        total, ok = 0.0, True
        for ob, sgn in zip(scene.obstacles, signs, strict=True):
            R, y = ob.geometry[0].radius, ob.pose[1]
            if sgn * y >= r + R:
                continue
            target = sgn * (r + R)
            ok = ok and ymin + R <= target <= ymax - R
            total += abs(target - y)
        if ok:
            options.append(total)
    best = min(options)
    result = solve(scene, planning_options=RTI)
    assert result.status == "feasible", result.message
    assert result.solver.planning == "rti"
    np.testing.assert_allclose(result.sum_d, best, rtol=0, atol=SUM_D_ATOL)
    # Free to steer, the robot passes between the bins, pushing each by r + R - 0.32.
    p = plan(base, options=RTI)
    assert p.reached_goal and _rti_steps(p) == len(p.steps)
    np.testing.assert_allclose(p.sum_y, 2 * (r + 0.3 - 0.32), rtol=0, atol=SUM_Y_ATOL)


def test_a_user_leaf_system_is_planned_with_rti():
    base = scenes.load("one_obstacle")
    scene = dc.replace(base, weights=dc.replace(base.weights, M_u=[1.0, 0.1]))
    robot = Unicycle_[None](RobotParams(time_step=scene.robot.time_step, lower=(-0.5, -3.0),
                                        upper=(1.0, 3.0)))
    rhp = RecedingHorizonProgram(scene, system=robot, options=RTI)
    p = plan(scene, options=RTI, program=rhp)
    assert p.reached_goal, p.message
    assert _rti_steps(p) >= 0.9 * len(p.steps), [s.attempts for s in p.steps]
    assert np.all(p.controls >= robot.control_lower() - 1e-12)
    assert np.all(p.controls <= robot.control_upper() + 1e-12)
    # The executed path is the user system's own step (explicit Euler of its derivatives).
    for k in range(len(p.controls)):
        np.testing.assert_allclose(p.trajectory[k + 1], step(robot, p.trajectory[k],
                                                             p.controls[k]), atol=EVAL_ATOL)


def test_user_linear_constraint_enters_the_qp():
    scene = _pass_one_disc(0.0)
    scene = dc.replace(scene, robot=dc.replace(scene.robot, limits=None))
    rhp = RecedingHorizonProgram(scene, options=RTI)
    rhp.prog.AddBoundingBoxConstraint(0.05, np.inf, rhp.X[1:, 1])
    p = plan(scene, options=RTI, program=rhp)
    assert p.reached_goal, p.message
    # Where the bound is active a Gauss-Newton step may not lower the merit (its linearisation
    # violates the bound slightly); SNOPT then takes that step.
    assert _rti_steps(p) >= 0.9 * len(p.steps), [s.attempts for s in p.steps]
    # Knots keep the bound to the QP's primal tolerance plus the linearisation error of one
    # Gauss-Newton step, which the merit check keeps at round-off here (the dynamics of the
    # constrained coordinate are linear in the controls at theta ~ 0).
    assert np.all(p.trajectory[1:, 1] >= 0.05 - 1e-4), p.trajectory[:, 1].min()


def test_a_nonlinear_user_constraint_falls_back_to_snopt():
    scene = _pass_one_disc(0.1)
    rhp = RecedingHorizonProgram(scene, options=RTI)
    rhp.prog.AddConstraint(cos(rhp.X[3, 2]) >= -2.0)
    p = plan(scene, options=RTI, program=rhp)
    assert p.reached_goal, p.message
    assert all(s.solver == "snopt" for s in p.steps)
    assert p.steps[0].attempts[0].startswith("rti: unsupported by the QP: generic_constraints")


def test_failing_steps_fall_back_to_snopt_then_ipopt_then_the_previous_plan(monkeypatch):
    # A QP that fails on every step, SNOPT that fails from step 5 and IPOPT at step 8 only.
    monkeypatch.setattr(mut.RtiSolver, "_solve_qp", lambda self, *a: (None, "forced failure"))
    scene = _pass_one_disc(0.1)
    scene = dc.replace(scene, planner=dc.replace(scene.planner, max_steps=12))
    rhp = RecedingHorizonProgram(scene, options=RTI)
    solve_one = rhp.solve
    calls = {"k": 0}

    def failing(guess, solver, *, cold=False):
        if solver == "ipopt" and calls["k"] == 8:
            raise RuntimeError("forced ipopt failure")
        if solver == "snopt" and calls["k"] >= 5:
            raise RuntimeError("forced snopt failure")
        return solve_one(guess, solver, cold=cold)

    monkeypatch.setattr(rhp, "solve", failing)
    p = plan(scene, options=RTI, program=rhp,
             progress=lambda k, x: calls.update(k=k + 1))
    solvers = [s.solver for s in p.steps]
    assert solvers[:5] == ["snopt"] * 5
    assert solvers[5:8] == ["ipopt"] * 3
    assert solvers[8] == "none" and p.steps[8].status == "failed"
    assert p.steps[0].attempts[0] == "rti: QP failed: forced failure (1)"
    assert [a.split(":")[0] for a in p.steps[8].attempts] == [
        "rti", "snopt", "snopt-cold", "snopt-stay", "ipopt-stay"]
    # The previous plan's next control moved the robot on.
    assert p.trajectory[9, 0] > p.trajectory[8, 0]


@pytest.mark.parametrize("qp_solver", ["osqp", "clarabel"])
def test_qp_solvers_agree(qp_solver):
    scene = scenes.load("two_side_by_side")
    plans = {}
    for name in ("daqp", qp_solver):
        rhp = RecedingHorizonProgram(scene, options=dc.replace(
            RTI, rti=mut.RtiOptions(qp_solver=name)))
        x0 = np.asarray(scene.start, float)
        rhp.set_initial_state(x0)
        res = rhp.solve(rhp.cold_guess(x0), "rti", cold=True)
        assert res.is_success(), res.status
        plans[name] = res.GetSolution(rhp.U)
    # OSQP stops at its default tolerances (eps 1e-3 relative on the QP's scale); the
    # merit check then takes the same or a shorter trust-region path.
    np.testing.assert_allclose(plans[qp_solver], plans["daqp"], rtol=0, atol=2e-2)


def test_bad_rti_options_name_the_field():
    with pytest.raises(ValueError, match="qp_solver 'cplex'"):
        mut.RtiOptions(qp_solver="cplex")
    with pytest.raises(ValueError, match="iterations"):
        mut.RtiOptions(iterations=0)


def test_scene_selects_rti():
    text = _pass_one_disc(0.1).to_yaml().replace("solver: snopt", "solver: rti")
    scene = load_scene_string(text)
    assert scene.planner.solver == "rti"
    p = plan(scene)
    assert p.reached_goal and _rti_steps(p) == len(p.steps)


def test_doorway_keeps_the_fixed_walls_clear_at_every_knot():
    # The walls enter the QP as linearised distance constraints at knots and midpoints.
    scene = scenes.load("doorway")
    rhp = RecedingHorizonProgram(scene, options=RTI)
    p = plan(scene, options=RTI, program=rhp)
    assert p.reached_goal, p.message
    assert _rti_steps(p) >= 0.9 * len(p.steps), [s.attempts for s in p.steps]
    assert all(rhp.admissible(x) for x in p.trajectory)
    # The plans' own rejections (a first control into fixed geometry) never happened.
    assert not any("rejected" in a for s in p.steps for a in s.attempts)


def test_a_user_bound_on_the_step_midpoints_of_a_two_input_robot_enters_the_qp(make_scene):
    # A two-input robot has L n_u = 2 L controls but 3 L midpoint coordinates: the QP must
    # linearise a bound on the midpoints through their own rows (a fixed pillar far from the
    # path makes the program hold midpoints).
    base = make_scene(
        "[!Disc {radius: 0.1}]",
        "  - {name: o, pose: [0, 0.35, 0], geometry: [!Disc {radius: 0.15}]}\n"
        "  - {name: pillar, mode: fixed, pose: [0, -0.8, 0], geometry: [!Disc {radius: 0.1}]}",
        start="[-1.5, 0.2, 0]", goal="[1.5, 0.2, 0]")
    scene = dc.replace(base, weights=dc.replace(base.weights, M_u=[1.0, 0.1]))
    robot = Unicycle_[None](RobotParams(time_step=scene.robot.time_step, lower=(-0.5, -3.0),
                                        upper=(1.0, 3.0)))
    rhp = RecedingHorizonProgram(scene, system=robot, options=RTI)
    assert rhp.fixed_constraint is not None
    rhp.prog.AddBoundingBoxConstraint(0.15, np.inf, rhp.midpoints[:, 1])
    p = plan(scene, options=RTI, program=rhp)
    assert p.reached_goal, p.message
    assert _rti_steps(p) >= 0.9 * len(p.steps), [s.attempts for s in p.steps]
    # The executed midpoints keep the bound to the QP's tolerance (as for the knots above).
    mid = (p.trajectory[:-1, 1] + p.trajectory[1:, 1]) / 2
    assert np.all(mid >= 0.15 - 1e-4), mid.min()


def _both_paths(pairs, poses):
    """``RobotPairs.pairs`` at poses through the penetration query and through the signed-
    distance query (the path a world with other shapes takes)."""
    fast = pairs.pairs(poses)
    radius, spheres = pairs._radius, pairs._spheres
    pairs._radius = pairs._spheres = None  # every witness point read from the query
    try:
        slow = pairs.pairs(poses)
    finally:
        pairs._radius, pairs._spheres = radius, spheres
    return fast, slow


@pytest.mark.parametrize("name", ["sofa", "doorway"])
def test_penetration_pairs_are_the_signed_distance_pairs_to_the_last_bit(name):
    # A disc robot among discs and boxes: the overlap residuals the rti step (and SNOPT's
    # cost) read come from the cheaper penetration query, with the same distances, normals and
    # witness points, bit for bit (the plans are the same plans), at any heading.
    scene = scenes.load(name)
    rhp = RecedingHorizonProgram(scene, options=PlanningOptions(solver="rti"))
    pairs = rhp.overlap.robot_pairs
    assert pairs._radius is not None
    rng = np.random.default_rng(0)
    obstacles = np.array([o.pose for o in scene.obstacles if o.mode != "fixed"], float)
    compared = 0
    for _ in range(20):
        # Robot copies around the obstacles, so that most of them penetrate one.
        poses = obstacles[rng.integers(len(obstacles), size=rhp.L)]
        poses = poses + rng.normal(0.0, [0.2, 0.2, 3.0], poses.shape)
        fast, slow = _both_paths(pairs, poses)
        for a, b in zip(fast, slow, strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        compared += len(fast[0])
    assert compared > 50


def test_a_world_with_convex_obstacles_keeps_the_signed_distance_query():
    # The penetration query's depths of convex shapes come from another algorithm than the
    # signed distance's: ias (three convex crates) reads its pairs through the signed distance.
    rhp = RecedingHorizonProgram(scenes.load("ias"), options=PlanningOptions(solver="rti"))
    assert rhp.overlap.robot_pairs._radius is None
