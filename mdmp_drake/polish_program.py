"""The displacement-polish program: pieces shared by the polish and the joint polish.

Both minimise sum_i c_i sqrt(|d_i|^2 + eps^2) (a smooth sum of weighted displacement magnitudes;
a planar obstacle's shift and turn are smoothed apart, ``add_displacement_cost``)
over the displaced obstacles' joint positions d_i, with the translated obstacles' origins kept
inside the workspace, one ``DistanceConstraint`` per geometry pair within reach (an aggregate
minimum-distance constraint smooths the maximum over all its pairs and, with many pairs near the
bound, demands more clearance than needed), solved by SNOPT.
"""

import numpy as np
from pydrake.multibody.inverse_kinematics import DistanceConstraint
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions
from pydrake.symbolic import sqrt as sym_sqrt

from mdmp_drake.geometry import displacement_parts, rotation_length
from mdmp_drake.scene import Obstacle, Scene

#: Clearance kept between obstacles and from fixed geometry and walls, in meters: well above
#: the verifier's touching tolerance (1e-6 m) so that polished solutions pass it robustly.
OBSTACLE_MARGIN = 2e-4
#: Extra clearance (m) asked of the polish's constraints over the required one, well above
#: SNOPT's feasibility tolerance (1e-7), so the independent clearance check accepts the result.
POLISH_SLACK = 1e-5
#: Smoothing of |d| in the polish objective (m or rad).
POLISH_EPS = 1e-3
#: SNOPT major feasibility tolerance of both polishes.
FEASIBILITY_TOL = 1e-7


def magnitude(d) -> float:
    """|d|: the norm of a translation or the absolute angle of a rotation."""
    return float(np.linalg.norm(np.atleast_1d(np.asarray(d, float))))


def add_displacement_cost(prog: MathematicalProgram, scene: Scene, ob: Obstacle, d) -> None:
    """c_i sqrt(|d|^2 + eps^2) for obstacle ``ob`` with displacement variables ``d`` (a planar
    one's c_i (sqrt(|(dx, dy)|^2 + eps^2) + rho_i sqrt(dtheta^2 + eps^2))), and, for a translated
    obstacle, bounds that keep its origin inside the workspace."""
    shift, turn = displacement_parts(ob.mode, d)
    c = float(ob.weight)
    for part, scale in ((shift, 1.0), (turn, rotation_length(ob))):
        if part:
            prog.AddCost(c * scale * sym_sqrt(sum(v * v for v in part) + POLISH_EPS**2))
    if shift:
        xmin, xmax, ymin, ymax = scene.workspace
        prog.AddBoundingBoxConstraint([xmin - ob.pose[0], ymin - ob.pose[1]],
                                      [xmax - ob.pose[0], ymax - ob.pose[1]], shift)


def add_pair_constraint(prog: MathematicalProgram, world, pair, required: float,
                        variables) -> None:
    """Geometry pair ``pair`` of ``world`` at least ``required`` + POLISH_SLACK apart."""
    c = DistanceConstraint(world.plant, pair, world.plant_context, required + POLISH_SLACK,
                           np.inf)
    prog.AddConstraint(c, variables)


def snopt(major_iterations: int, optimality_tolerance: float, *,
          hessian_updates: int | None = None, minor_iterations: int | None = None
          ) -> tuple[SnoptSolver, SolverOptions]:
    """The solver and its options for a polish; ``hessian_updates``: the number of pairs
    SNOPT's limited-memory quasi-Newton Hessian keeps (its default, 10, when None);
    ``minor_iterations``: SNOPT's limit on the minor iterations of the whole solve (its
    default when None)."""
    solver = SnoptSolver()
    opts = SolverOptions()
    opts.SetOption(solver.id(), "Major iterations limit", int(major_iterations))
    opts.SetOption(solver.id(), "Major feasibility tolerance", FEASIBILITY_TOL)
    opts.SetOption(solver.id(), "Major optimality tolerance", optimality_tolerance)
    if hessian_updates is not None:
        opts.SetOption(solver.id(), "Hessian updates", int(hessian_updates))
    if minor_iterations is not None:
        opts.SetOption(solver.id(), "Iterations limit", int(minor_iterations))
    return solver, opts


def solution_status(res) -> str:
    """"<SolutionResult name> (info <SNOPT info>)"."""
    return f"{res.get_solution_result().name} (info {res.get_solver_details().info})"
