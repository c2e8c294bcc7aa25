"""Joint polish: Definition 1 as one NLP over the path, its controls and the displacements.

The two phases of the paper fix the path before choosing displacements, so a path that brushes
an obstacle it could have missed by a centimetre pays for it in the refinement. Seeded with the
refined solution, this program moves both at once:

    min  sum_i c_i sqrt(|d_i|^2 + eps^2) + w_u sum_k ||u_k||^2
    s.t. x_0 = x^0, x_T within the goal tolerance, x_{k+1} = f(x_k, u_k) (the robot LeafSystem's
         own step, as in the planning phase), u_k in U,
         the robot clear of every obstacle (displaced), fixed geometry and the walls at S samples
         per step (``MinimumDistanceLowerBoundConstraint`` on a one-robot plant, per sample),
         displaced obstacles clear of each other, fixed geometry and walls (``DistanceConstraint``
         per pair within reach).

Between two samples of a step the robot may cut a corner the samples do not see; the sample
clearance covers it: for a robot that is one centred disc of radius r and samples s apart, the
sagitta r - sqrt(r^2 - (s/2)^2); otherwise half the largest motion of a robot point between
samples. The result's trajectory is the rollout of the optimised controls through the system's
step, and the caller keeps it only when the independent verifier passes and sum d drops.
"""

import dataclasses as dc
import math
import time

import numpy as np
from pydrake.multibody.inverse_kinematics import (
    DistanceConstraint,
    MinimumDistanceLowerBoundConstraint,
)
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions
from pydrake.symbolic import sqrt as sym_sqrt

from mdmp_drake.refinement import OBSTACLE_MARGIN, POLISH_EPS, POLISH_SLACK, magnitude
from mdmp_drake.scene import Scene
from mdmp_drake.systems import discrete_step_expressions, step
from mdmp_drake.world import OBSTACLE, World, centred_disc_radius, geometry_extent

#: Robot poses checked per step of the path.
SAMPLES_PER_STEP = 2
#: Weight of the control effort that keeps the optimised path smooth.
CONTROL_WEIGHT = 1e-4
#: Pairs of obstacle geometries closer than this (m) at the seed get a distance constraint.
PAIR_DISTANCE = 0.3
#: Influence distance of the robot clearance constraint, in meters.
INFLUENCE = 0.1


@dc.dataclass
class JointResult:
    success: bool
    message: str
    trajectory: np.ndarray
    controls: np.ndarray
    displacements: dict[int, np.ndarray]
    solver_status: str
    wall_s: float


def _sample_margin(scene: Scene, reach: float, turn: float) -> float:
    """Clearance covering the gaps between robot samples (see the module docstring)."""
    s = reach / SAMPLES_PER_STEP
    r = centred_disc_radius(scene.robot.geometry)
    if r is not None:
        return r - math.sqrt(max(r * r - (s / 2) ** 2, 0.0)) + OBSTACLE_MARGIN
    motion = (reach + geometry_extent(scene.robot.geometry) * turn) / SAMPLES_PER_STEP
    return motion / 2 + OBSTACLE_MARGIN


def joint_polish(scene: Scene, system, trajectory: np.ndarray, controls: np.ndarray,
                 displacements: dict[int, np.ndarray], *, major_iterations: int = 80
                 ) -> JointResult:
    """Optimise the path and the displacements together (see the module docstring)."""
    t0 = time.perf_counter()
    X0 = np.asarray(trajectory, float)
    n_u = system.num_inputs()
    U0 = np.asarray(controls, float).reshape(len(X0) - 1, n_u)
    T = len(U0)
    free = sorted(i for i, d in displacements.items() if magnitude(d) > 0)
    if T == 0 or not free:
        return JointResult(False, "nothing to optimise", X0, U0, dict(displacements), "none",
                           time.perf_counter() - t0)
    lo_u, hi_u = system.control_lower(), system.control_upper()
    bound = np.where(np.isfinite(np.maximum(abs(lo_u), abs(hi_u))),
                     np.maximum(abs(lo_u), abs(hi_u)), 1.0)
    h = 1.0 if system.is_discrete() else scene.robot.time_step
    reach = float(np.hypot(bound[0], bound[1 % n_u] if n_u > 1 else 0.0)) * h
    turn = float(bound[2]) * h if n_u > 2 else 0.0
    margin = _sample_margin(scene, reach, turn)

    # Obstacles that stay put are welded in this program's plants: the constraints' gradients
    # then cover only the path and the free obstacles.
    free_set = set(free)
    sub = dc.replace(scene, obstacles=[o if (i in free_set or o.mode == "fixed")
                                       else dc.replace(o, mode="fixed")
                                       for i, o in enumerate(scene.obstacles)])
    robot_world = World(sub, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=True)
    obstacle_world = World(sub, robot_copies=0, obstacle_pairs=True)
    movable = free

    prog = MathematicalProgram()
    X = prog.NewContinuousVariables(T + 1, 3, "x")
    U = prog.NewContinuousVariables(T, n_u, "u")
    D = {i: prog.NewContinuousVariables(len(obstacle_world.obstacle_q_indices(i)), f"d{i}")
         for i in movable}
    seed_d = {i: np.asarray(displacements.get(i, np.zeros(len(D[i]))), float)
              for i in movable}

    # Endpoints and dynamics.
    start, goal = np.asarray(scene.start, float), np.asarray(scene.goal, float)
    prog.AddBoundingBoxConstraint(start, start, X[0])
    tol = scene.planner.goal_tolerance / math.sqrt(2) * 0.9
    ang = scene.planner.goal_angle_tolerance
    g_lo = np.array([goal[0] - tol, goal[1] - tol, -np.inf if ang >= math.pi else X0[-1, 2]])
    g_hi = np.array([goal[0] + tol, goal[1] + tol, np.inf if ang >= math.pi else X0[-1, 2]])
    if ang < math.pi:  # keep the heading within the tolerance of the goal's, near the seed's
        wrap = goal[2] + round((X0[-1, 2] - goal[2]) / (2 * math.pi)) * 2 * math.pi
        g_lo[2], g_hi[2] = wrap - 0.9 * ang, wrap + 0.9 * ang
    prog.AddBoundingBoxConstraint(g_lo, g_hi, X[T])
    xs, us, f = discrete_step_expressions(system)
    for k in range(T):
        sub = {xs[a]: X[k, a] for a in range(3)} | {us[b]: U[k, b] for b in range(n_u)}
        prog.AddConstraint(np.array([X[k + 1, a] - f[a].Substitute(sub) == 0
                                     for a in range(3)]))
    prog.AddBoundingBoxConstraint(np.tile(lo_u, T), np.tile(hi_u, T), U.reshape(-1))
    for k in range(T):
        prog.AddQuadraticCost(2 * CONTROL_WEIGHT * np.eye(n_u), np.zeros(n_u), U[k])

    # Displacement cost and workspace bounds on the obstacles' origins.
    xmin, xmax, ymin, ymax = scene.workspace
    for i in free:
        ob = scene.obstacles[i]
        prog.AddCost(ob.weight * sym_sqrt(sum(v * v for v in D[i]) + POLISH_EPS**2))
        if ob.mode == "translate":
            prog.AddBoundingBoxConstraint([xmin - ob.pose[0], ymin - ob.pose[1]],
                                          [xmax - ob.pose[0], ymax - ob.pose[1]], D[i])

    # Robot clearance at SAMPLES_PER_STEP poses per step.
    robot_c = MinimumDistanceLowerBoundConstraint(
        robot_world.plant, margin, robot_world.plant_context, None, INFLUENCE)
    rq = robot_world.robot_q_indices()[0]

    def robot_vars(pose_vars):
        v = np.empty(robot_world.nq, dtype=object)
        v[rq] = pose_vars
        for i in movable:
            v[robot_world.obstacle_q_indices(i)] = D[i]
        return v

    prog.SetInitialGuess(X, X0)
    prog.SetInitialGuess(U, U0)
    for i in movable:
        prog.SetInitialGuess(D[i], seed_d[i])
    for k in range(T):
        prog.AddConstraint(robot_c, robot_vars(X[k + 1]))
        for j in range(1, SAMPLES_PER_STEP):
            a = j / SAMPLES_PER_STEP
            P = prog.NewContinuousVariables(3, f"p{k}_{j}")
            prog.AddLinearEqualityConstraint(
                np.hstack([np.eye(3), -(1 - a) * np.eye(3), -a * np.eye(3)]), np.zeros(3),
                np.concatenate([P, X[k], X[k + 1]]))
            prog.AddConstraint(robot_c, robot_vars(P))
            prog.SetInitialGuess(P, (1 - a) * X0[k] + a * X0[k + 1])

    # Obstacle clearance, per pair within reach of a free obstacle at the seed.
    for i in movable:
        obstacle_world.set_displacement(i, seed_d[i])
    owners = obstacle_world.owners
    oq = {i: obstacle_world.obstacle_q_indices(i) for i in movable}
    ovars = np.empty(obstacle_world.nq, dtype=object)
    for i in movable:
        ovars[oq[i]] = D[i]
    count = 0
    for r in obstacle_world.query_object.ComputeSignedDistancePairwiseClosestPoints(
            PAIR_DISTANCE):
        oa, ob = owners[r.id_A], owners[r.id_B]
        if not ((oa.kind == OBSTACLE and oa.index in free_set)
                or (ob.kind == OBSTACLE and ob.index in free_set)):
            continue
        c = DistanceConstraint(obstacle_world.plant, (r.id_A, r.id_B),
                               obstacle_world.plant_context, OBSTACLE_MARGIN + POLISH_SLACK,
                               np.inf)
        prog.AddConstraint(c, ovars)
        count += 1

    solver = SnoptSolver()
    opts = SolverOptions()
    opts.SetOption(solver.id(), "Major iterations limit", int(major_iterations))
    opts.SetOption(solver.id(), "Major feasibility tolerance", 1e-7)
    opts.SetOption(solver.id(), "Major optimality tolerance", 1e-4)
    try:
        res = solver.Solve(prog, prog.initial_guess(), opts)
    except RuntimeError as e:
        return JointResult(False, f"joint solve raised: {e}", X0, U0, dict(displacements),
                           "error", time.perf_counter() - t0)
    status = f"{res.get_solution_result().name} (info {res.get_solver_details().info})"
    Us = res.GetSolution(U)
    if not np.all(np.isfinite(Us)):
        return JointResult(False, "joint solve returned non-finite values", X0, U0,
                           dict(displacements), status, time.perf_counter() - t0)
    Us = np.clip(Us, lo_u, hi_u)
    Xs = [start]
    for k in range(T):
        Xs.append(np.asarray(step(system, Xs[-1], Us[k]), float))
    out = {i: np.asarray(res.GetSolution(D[i]), float) for i in free}
    out = {i: d for i, d in out.items() if magnitude(d) > 1e-9}
    return JointResult(True, f"joint polish ({count} obstacle pairs, margin {margin:.2e} m)",
                       np.array(Xs), Us, out, status, time.perf_counter() - t0)
