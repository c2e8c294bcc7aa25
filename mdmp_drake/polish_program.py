"""The displacement-polish program: pieces shared by the polish and the joint polish.

Both minimise sum_i c_i sqrt(|d_i|^2 + eps^2) (a smooth sum of weighted displacement magnitudes;
a planar obstacle's shift and turn are smoothed apart, ``add_displacement_cost``, or all terms
as one ``DisplacementCost``) over the displaced obstacles' joint positions d_i, with the
translated obstacles' origins kept inside the workspace, a clearance per geometry pair within
reach (an aggregate minimum-distance constraint smooths the maximum over all its pairs and, with
many pairs near the bound, demands more clearance than needed), solved by SNOPT. The joint
polish states its pairs as one ``DistanceConstraint`` each; the displacement polish as the
entries of one vectorised constraint per round (``mdmp_drake.pair_clearance``).
"""

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.inverse_kinematics import DistanceConstraint
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions
from pydrake.symbolic import sqrt as sym_sqrt

from mdmp_drake.geometry import displacement_parts, rotation_length, zero_displacement
from mdmp_drake.scene import Obstacle, Scene, robot_scale, scaled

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


def obstacle_margin(scene: Scene) -> float:
    """OBSTACLE_MARGIN (m) at the robot's scale (``mdmp_drake.scale``): the absolute value
    on every bundled scene; a robot of a hundredth of the size keeps a hundredth of it, which
    stays 20 times the verifier's touching tolerance there (1 um or a thousandth of the
    smallest feature)."""
    return scaled(OBSTACLE_MARGIN, robot_scale(scene))


def polish_slack(scene: Scene) -> float:
    """POLISH_SLACK (m) at the robot's scale, in proportion to ``obstacle_margin``."""
    return scaled(POLISH_SLACK, robot_scale(scene))


def polish_eps(scene: Scene) -> float:
    """POLISH_EPS (m) of a translation at the robot's scale: below it |d| is smoothed to a
    quadratic, so an absolute 1 mm would keep the polish from shrinking a 1 mm displacement
    of a small scene. A rotation's smoothing (rad) stays POLISH_EPS."""
    return scaled(POLISH_EPS, robot_scale(scene))


def magnitude(d) -> float:
    """|d|: the norm of a translation or the absolute angle of a rotation."""
    return float(np.linalg.norm(np.atleast_1d(np.asarray(d, float))))


def add_displacement_cost(prog: MathematicalProgram, scene: Scene, ob: Obstacle, d) -> None:
    """c_i sqrt(|d|^2 + eps^2) for obstacle ``ob`` with displacement variables ``d`` (a planar
    one's c_i (sqrt(|(dx, dy)|^2 + eps^2) + rho_i sqrt(dtheta^2 + eps^2))), and, for a translated
    obstacle, bounds that keep its origin inside the workspace."""
    shift, turn = displacement_parts(ob.mode, d)
    c = float(ob.weight)
    for part, scale, eps in ((shift, 1.0, polish_eps(scene)),
                             (turn, rotation_length(ob), POLISH_EPS)):
        if part:
            prog.AddCost(c * scale * sym_sqrt(sum(v * v for v in part) + eps**2))
    if shift:
        xmin, xmax, ymin, ymax = scene.workspace
        prog.AddBoundingBoxConstraint([xmin - ob.pose[0], ymin - ob.pose[1]],
                                      [xmax - ob.pose[0], ymax - ob.pose[1]], shift)


def autodiff_eval(evaluate, x: np.ndarray) -> np.ndarray:
    """A generic cost or constraint of a MathematicalProgram evaluated by ``evaluate(x) ->
    (values (k,), Jacobian (k, n))`` on floats: floats in, the values out; AutoDiffXd in, the
    values carrying the chain rule's derivatives."""
    if x.dtype != object:
        return evaluate(np.asarray(x, float))[0]
    value, jac = evaluate(ExtractValue(x).ravel())
    grad = ExtractGradient(x)
    if grad.shape != (len(x), len(x)) or not np.array_equal(grad, np.eye(len(x))):
        # Without BLAS: a small product that BLAS's threads only slow down.
        jac = np.einsum("kn,nm->km", jac, grad)
    return InitializeAutoDiff(value, jac).ravel()


class DisplacementCost:
    """sum_i c_i s_i sqrt(|part_i|^2 + eps^2) over the parts (shift, turn) of several
    obstacles' displacements, as one cost with an analytic gradient (the sum of the terms
    ``add_displacement_cost`` adds one by one).

    Args:
        scene: the scene (weights c_i, rotation lengths).
        obstacles: indices of the obstacles, in the order of their variables.
    """

    def __init__(self, scene: Scene, obstacles: list[int]):
        groups, scales, smoothing, start = [], [], [], 0
        shift_eps = polish_eps(scene)
        for i in obstacles:
            ob = scene.obstacles[i]
            size = len(zero_displacement(ob.mode))
            shift, turn = displacement_parts(ob.mode, list(range(start, start + size)))
            for part, scale, eps in ((shift, 1.0, shift_eps),
                                     (turn, rotation_length(ob), POLISH_EPS)):
                if part:
                    groups.append(part)
                    scales.append(float(ob.weight) * scale)
                    smoothing.append(eps**2)
            start += size
        #: Variables of each part (padded with the part's first), and whether each is real.
        width = max((len(g) for g in groups), default=1)
        self.columns = np.array([g + g[:1] * (width - len(g)) for g in groups], int
                                ).reshape(-1, width)
        self.real = np.array([[k < len(g) for k in range(width)] for g in groups], bool
                             ).reshape(-1, width)
        self.scales = np.array(scales, float)
        #: eps**2 of each part: POLISH_EPS at the robot's scale for a shift, POLISH_EPS for a turn.
        self.smoothing = np.array(smoothing, float)
        self.nx = start

    def evaluate(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """(the cost, its gradient (nx,)) at ``x``."""
        v = np.where(self.real, np.asarray(x, float)[self.columns], 0.0)
        norm = np.sqrt((v * v).sum(axis=1) + self.smoothing)
        grad = np.zeros(self.nx)
        np.add.at(grad, self.columns[self.real],
                  (self.scales[:, None] * v / norm[:, None])[self.real])
        return float(self.scales @ norm), grad

    def _as_vector(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        value, grad = self.evaluate(x)
        return np.array([value]), grad[None, :]

    def __call__(self, x: np.ndarray):
        return autodiff_eval(self._as_vector, x)[0]


def add_displacement_costs(prog: MathematicalProgram, scene: Scene, obstacles: list[int],
                           variables) -> None:
    """``add_displacement_cost`` for several obstacles (``variables``: theirs, concatenated in
    the order of ``obstacles``) as one ``DisplacementCost``, with the same workspace bounds."""
    prog.AddCost(DisplacementCost(scene, obstacles), variables)
    start = 0
    for i in obstacles:
        ob = scene.obstacles[i]
        size = len(zero_displacement(ob.mode))
        shift, _ = displacement_parts(ob.mode, variables[start:start + size])
        if shift:
            xmin, xmax, ymin, ymax = scene.workspace
            prog.AddBoundingBoxConstraint([xmin - ob.pose[0], ymin - ob.pose[1]],
                                          [xmax - ob.pose[0], ymax - ob.pose[1]], shift)
        start += size


def add_pair_constraint(prog: MathematicalProgram, world, pair, required: float,
                        variables, *, slack: float = POLISH_SLACK) -> None:
    """Geometry pair ``pair`` of ``world`` at least ``required`` + ``slack`` apart (m;
    ``polish_slack`` of the scene for a small robot)."""
    c = DistanceConstraint(world.plant, pair, world.plant_context, required + slack, np.inf)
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
