"""Planning phase: receding-horizon direct transcription with the overlap penalty.

At every time k, from the current state x_k, one NLP over L look-ahead samples is solved
(paper section "Planning Phase", cost J_k):

    min  sum_{l<L} ||u_{k+l}||^2_{M_u} + sum_{l=1..L} [ rho(x_{k+l} - x^g; M_x)
                                                        + sum_i M_i md_i(x_{k+l})^2 ]
         + rho(x_{k+L} - x^g; M_g)
    s.t. x_k fixed, x_{k+l+1} = f(x_{k+l}, u_{k+l}), u in U, robot inside the workspace and clear
         of fixed geometry.

Decision variables are the states and controls at every sample (direct transcription); the
step f is the robot LeafSystem's own (``mdmp_drake.systems.discrete_step_expressions``: the
periodic update of a discrete system, an explicit-Euler step of a continuous one), substituted per
sample as symbolic Expression constraints that Drake evaluates in C++. The overlap penalty is one
cost over all knots, evaluated by one SceneGraph query with a robot copy per knot
(``mdmp_drake.overlap``). Fixed geometry and the walls are a hard constraint
(``MinimumDistanceLowerBoundConstraint``), not a penalty.

rho is the paper's squared Mahalanobis norm ||e||^2_M within ``weights.huber_delta`` of the goal
and grows linearly beyond it (a pseudo-Huber function). With the purely quadratic goal term the
pull towards the goal weakens as the robot approaches it, and the robot stalls where that pull
balances the overlap penalty of the clutter ahead; a linear pull keeps pushing through.

The program is built once; each step only updates the initial-state bounds and the guess (the
previous solution shifted by one sample). The first control is applied through the system's own
step, and the loop repeats until the robot is within tolerance of the goal or the step cap is hit
(an explicit failure). Each step walks the attempt ladder (``attempt_ladder``: warm, cold and
staying starts with the primary solver, then a staying start with the other one); when every
attempt fails the previous plan's next control is applied; when the robot stops making progress
the overlap weights are halved (a continuation) so that it can push through. The executed path's
overlaps come from ``mdmp_drake.path``.
"""

import contextlib
import dataclasses as dc
import enum
import math
import time
from collections.abc import Callable
from typing import Literal

import numpy as np
from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
from pydrake.solvers import (
    IpoptSolver,
    MathematicalProgram,
    MathematicalProgramResult,
    SnoptSolver,
    SolverOptions,
)
from pydrake.symbolic import cos as sym_cos
from pydrake.symbolic import sqrt as sym_sqrt

from mdmp_drake.geometry import wrap_angle
from mdmp_drake.guide import Guide, RouteFollower, guide_for
from mdmp_drake.overlap import OverlapPenalty, local_overlap_worlds, overlap_world
from mdmp_drake.path import ObstacleOverlap, path_overlaps
from mdmp_drake.program_check import ProgramTerms, added_terms, own_bindings
from mdmp_drake.result import StepRecord
from mdmp_drake.rti import RtiOptions, RtiSolver, binding_counts
from mdmp_drake.scale import robot_scale, scaled
from mdmp_drake.scene import Scene
from mdmp_drake.systems import RobotParams, make_robot, step
from mdmp_drake.terminal import Turn, final_turn, heading_fixed, turn_steps
from mdmp_drake.transcription import (
    add_dynamics,
    add_interpolated_pose,
    sample_gap,
    step_reach,
)
from mdmp_drake.wording import counted
from mdmp_drake.world import World, centred_disc_radius, geometry_extent

#: Clearance the planner keeps from fixed geometry and the walls, in meters, for a robot of at
#: least ``mdmp_drake.scale.REFERENCE_SCALE`` (smaller ones keep it in proportion: ``scaled``).
#: The verifier accepts touching; this margin absorbs the solver's constraint tolerance and the
#: deviation of the straight path between two knots from the knots themselves.
FIXED_MARGIN = 2e-3
#: SNOPT infos accepted as a usable step: 1 optimal; 31/32 iteration limits (the real-time-
#: iteration early stop: the plan keeps improving over the following steps); 3 (requested
#: accuracy not reached) and 41 (no further improvement) only with the dynamics satisfied.
SNOPT_ACCEPT = {1, 3, 31, 32, 41}
SNOPT_NEEDS_FEASIBLE = {3, 41}
#: Ipopt::SolverReturn values accepted as a usable step (see ``usable``).
IPOPT_ACCEPT = {0, 1, 4}
#: Lateral bend of the cold-start guess, in meters (see ``cold_guess``; scaled with the robot).
SYMMETRY_BREAK = 1e-3
#: Largest dynamics / bound residual (m, rad) of an accepted step, for a robot of at least
#: ``mdmp_drake.scale.REFERENCE_SCALE`` (a smaller one's is smaller in proportion).
FEASIBILITY_TOL = 1e-5


class PlanningError(RuntimeError):
    """The planning phase could not run (bad model, solver missing)."""


@dc.dataclass
class PlanningOptions:
    """Solver settings of the planning phase (scene-independent).

    Attributes:
        solver: "snopt", "ipopt" or "rti" (Gauss-Newton QPs, ``mdmp_drake.rti``); None takes
            the scene's planner.solver.
        major_iterations: SNOPT major iteration limit per step (IPOPT: max_iter). A small limit
            with the warm start is a real-time-iteration scheme: the plan is refined over steps.
        optimality_tolerance: SNOPT major optimality tolerance (IPOPT: tol).
        stall_window: steps over which progress towards the goal is measured.
        stall_progress: least progress (m) over the window before the overlap weights are halved,
            for a robot of at least ``mdmp_drake.scale.REFERENCE_SCALE``; a smaller robot's is
            smaller in proportion (``mdmp_drake.scale.scaled``).
        min_overlap_scale: below this overlap-weight scale the penalty is dropped altogether.
        max_failed_steps: consecutive failed solves before giving up.
        rti: settings of the rti solver.
        route: which guide route the goal pull follows (``mdmp_drake.guide.guide_for``): 1 the
            cost-to-go field's carrot where fixed geometry hides the goal, r > 1 route r all the
            way (the multi-starts of ``mdmp_drake.starts``).
    """

    solver: str | None = None
    major_iterations: int = 5
    optimality_tolerance: float = 1e-2
    stall_window: int = 20
    stall_progress: float = 0.05
    min_overlap_scale: float = 1e-3
    max_failed_steps: int = 10
    rti: RtiOptions = dc.field(default_factory=RtiOptions)
    route: int = 1


#: How the planning phase ended: the goal reached, the step cap hit, no progress with no overlap
#: penalty left, or the step solves failing.
PlanningStatus = Literal["reached", "step_cap", "stalled", "solver_failure"]


@dc.dataclass
class PlanningResult:
    """Output of the planning phase."""

    trajectory: np.ndarray
    controls: np.ndarray
    times: np.ndarray
    reached_goal: bool
    status: PlanningStatus
    message: str
    steps: list[StepRecord]
    #: obstacle name -> its overlaps along the executed path (touched obstacles only).
    overlaps: dict[str, ObstacleOverlap]
    wall_s: float

    @property
    def sum_y(self) -> float:
        return float(sum(o.y for o in self.overlaps.values()))

    @property
    def touched(self) -> int:
        return len(self.overlaps)

    def step_times_ms(self) -> np.ndarray:
        return np.array([s.wall_ms for s in self.steps])


def robot_system(scene: Scene):
    """The scene's robot LeafSystem (float), with the scene's control limits and time step."""
    lo, hi = scene.control_limits()
    params = RobotParams(time_step=scene.robot.time_step, lower=tuple(lo), upper=tuple(hi))
    try:
        return make_robot(scene.robot.model, params)
    except ValueError as e:
        raise PlanningError(str(e)) from None


#: Cap (m) on the clearance kept from fixed geometry by a robot that is not a centred disc; the
#: exact bound there (half the largest motion of a robot point between samples) would close
#: doorways. Between the samples such a robot may graze a wall by up to this much, which the
#: verifier then reports. Scaled with the robot, as FIXED_MARGIN.
NON_DISC_GAP_CAP = 5e-3
#: Least distance (m) at which the fixed-geometry constraint starts to act (its influence
#: distance; a quarter of the robot's extent when that is more). Scaled with the robot.
FIXED_INFLUENCE = 0.3


def fixed_clearance(scene: Scene, reach: float, scale: float) -> float:
    """Clearance from fixed geometry at the planner's samples (knots and step midpoints, c =
    reach / 2 apart): for a robot that is one centred disc of radius r, the sagitta of that
    chord (``mdmp_drake.geometry.sagitta``), or c / 2 when the chord is longer than the
    diameter (c / 2 >= r: the samples' discs do not overlap); otherwise the gap is capped at
    NON_DISC_GAP_CAP. Both on top of FIXED_MARGIN, the absolute lengths scaled with the
    robot's ``scale`` (m)."""
    margin = scaled(FIXED_MARGIN, scale)
    r = centred_disc_radius(scene.robot.geometry)
    if r is not None and reach / 4 >= r:
        return margin + reach / 4
    return margin + sample_gap(scene.robot.geometry, reach / 2,
                               other=scaled(NON_DISC_GAP_CAP, scale))


def _fixed_obstacles(scene: Scene) -> list:
    """The fixed obstacles the robot can touch: those wholly outside the workspace are pruned
    (a far one would otherwise add the fixed-geometry constraint and change the plan)."""
    return [o for o in scene.obstacles if o.mode == "fixed" and _reaches_workspace(o, scene)]


def _reaches_workspace(ob, scene: Scene) -> bool:
    """Whether obstacle ``ob``'s bounding circle meets the workspace rectangle."""
    xmin, xmax, ymin, ymax = scene.workspace
    x, y = ob.pose[0], ob.pose[1]
    gap = math.hypot(max(xmin - x, 0.0, x - xmax), max(ymin - y, 0.0, y - ymax))
    return gap < geometry_extent(ob.geometry)


def _pseudo_huber(sq, delta: float, m: float):
    """2 delta^2 m (sqrt(1 + sq / (m delta^2)) - 1): equals sq for small sq, linear beyond."""
    if not math.isfinite(delta):
        return sq
    c = m * delta * delta
    return 2.0 * c * (sym_sqrt(1.0 + sq / c) - 1.0)


def goal_reached(scene: Scene, x: np.ndarray) -> bool:
    g = scene.goal
    p = scene.planner
    if math.hypot(x[0] - g[0], x[1] - g[1]) > p.goal_tolerance:
        return False
    if p.goal_angle_tolerance >= math.pi:
        return True
    return abs(wrap_angle(x[2] - g[2])) <= p.goal_angle_tolerance


class RecedingHorizonProgram:
    """The MathematicalProgram of one receding-horizon step, built once and re-solved.

    Attributes:
        prog: the MathematicalProgram (add your own costs or constraints to it).
        X: (L+1) x 3 state variables, X[0] fixed to the current state.
        U: L x n_u control variables.
        overlap: the OverlapPenalty cost evaluator.
    """

    def __init__(self, scene: Scene, *, system=None, options: PlanningOptions | None = None):
        self.scene = scene
        self.options = options or PlanningOptions()
        self.system = system if system is not None else robot_system(scene)
        #: the robot's scale (m) and the clearance (m) kept from fixed geometry at that scale.
        self.scale = robot_scale(scene, step=self._reach())
        self.margin = scaled(FIXED_MARGIN, self.scale)
        self.feasibility_tol = scaled(FEASIBILITY_TOL, self.scale)
        self.L = L = scene.planner.horizon
        self.n_u = n_u = self.system.num_inputs()
        self.prog = prog = MathematicalProgram()
        self.X = prog.NewContinuousVariables(L + 1, 3, "x")
        self.U = prog.NewContinuousVariables(L, n_u, "u")
        # Dynamics from the LeafSystem's symbolic form, one 3-row constraint per sample.
        self.dynamics = add_dynamics(prog, self.system, self.X, self.U)
        self.initial_state = prog.AddBoundingBoxConstraint(np.zeros(3), np.zeros(3), self.X[0])
        self.u_lower, self.u_upper = self.system.control_lower(), self.system.control_upper()
        prog.AddBoundingBoxConstraint(np.tile(self.u_lower, L), np.tile(self.u_upper, L),
                                      self.U.reshape(-1))
        disc_radius = centred_disc_radius(scene.robot.geometry)
        self.disc_robot = disc_radius is not None
        self._add_workspace_bounds(disc_radius)
        self._add_costs()
        self._add_overlap_penalty()
        # Fixed geometry and walls: a hard minimum-distance constraint, unless the workspace
        # bounds above are already exact.
        self.fixed_constraint = None
        self._fixed_on = self._fixed_near = True
        if _fixed_obstacles(scene) or disc_radius is None:
            self._add_fixed_constraint()
        self._snopt = SnoptSolver()
        self._ipopt = IpoptSolver()
        # Bindings added after these are the user's (the rti solver takes the linear ones).
        self.base_bindings = binding_counts(prog)
        # The program's own bindings: the others are the user's (``added_terms``).
        self._own = own_bindings(prog)
        self._rti: RtiSolver | None = None
        self._guess_index: list | None = None

    def _add_workspace_bounds(self, disc_radius: float | None) -> None:
        """Bounds on the robot origin; exact for a centred disc robot, and a necessary condition
        otherwise (the fixed-geometry constraint does the rest)."""
        xmin, xmax, ymin, ymax = self.scene.workspace
        shrink = disc_radius + self.margin if disc_radius is not None else 0.0
        lo_x = np.array([xmin + shrink, ymin + shrink, -np.inf])
        hi_x = np.array([xmax - shrink, ymax - shrink, np.inf])
        if np.all(lo_x[:2] < hi_x[:2]):
            self.prog.AddBoundingBoxConstraint(np.tile(lo_x, self.L), np.tile(hi_x, self.L),
                                               self.X[1:].reshape(-1))

    def _add_costs(self) -> None:
        """Control effort and the goal terms of J_k (see the module docstring)."""
        prog, X, U, L, n_u = self.prog, self.X, self.U, self.L, self.n_u
        w = self.scene.weights
        if len(w.M_u) != n_u:
            raise PlanningError(f"weights.M_u has {len(w.M_u)} entries but the robot system "
                                f"{type(self.system).__name__} has {n_u} inputs")
        Mu = np.diag(np.asarray(w.M_u, float))
        for k in range(L):
            prog.AddQuadraticCost(2.0 * Mu, np.zeros(n_u), U[k], is_convex=True)
        self.goal = goal = np.asarray(self.scene.goal, float)
        self._add_pull(goal[:2])
        for k in range(1, L + 1):
            M = np.asarray(w.M_g if k == L else w.M_x, float)
            if M[2] > 0:
                prog.AddCost(2.0 * M[2] * (1.0 - sym_cos(X[k, 2] - goal[2])))

    def _add_pull(self, target: np.ndarray) -> None:
        """The position terms of the goal pull, towards ``target`` (x, y): the goal, or the
        guide route's carrot (``set_target``)."""
        w, X, L = self.scene.weights, self.X, self.L
        self.target = np.array(target, float)
        self._pull = []
        for k in range(1, L + 1):
            M = np.asarray(w.M_g if k == L else w.M_x, float)
            if M[0] > 0 or M[1] > 0:
                sq = (M[0] * (X[k, 0] - self.target[0]) ** 2
                      + M[1] * (X[k, 1] - self.target[1]) ** 2)
                self._pull.append(self.prog.AddCost(_pseudo_huber(sq, w.huber_delta,
                                                                  max(M[0], M[1]))))

    def set_target(self, target: np.ndarray) -> None:
        """Aim the goal pull's position terms at ``target`` (x, y); unchanged when it is the
        current one."""
        if np.array_equal(np.asarray(target[:2], float), self.target):
            return
        for binding in self._pull:
            self.prog.RemoveCost(binding)
        self._add_pull(np.asarray(target[:2], float))
        self._own.update(self._pull)

    def added_terms(self) -> ProgramTerms:
        """The constraints and costs added to ``prog`` after it was built, as terms over the
        knots X and U; ``solve`` keeps them through every phase and checks them on the final
        plan (``mdmp_drake.program_check``)."""
        return added_terms(self.prog, self.X, self.U, self._own)

    def _add_overlap_penalty(self) -> None:
        """sum_i M_i md_i^2 over all knots, one cost on a plant with a robot copy per knot."""
        self.overlap = None
        if self.scene.movable():
            local = local_overlap_worlds(self.scene, self.L, self.L * self._reach())
            self.overlap_world = (overlap_world(self.scene, self.L) if local is None
                                  else local.build(np.array([self.scene.start])))
            self.overlap = OverlapPenalty(self.scene, self.overlap_world, local=local)
            self.overlap_cost = self.prog.AddCost(self.overlap, self.X[1:].reshape(-1))

    def _add_fixed_constraint(self) -> None:
        """Clearance from fixed geometry and walls at every knot and step midpoint.

        One constraint per sample on a one-robot plant: the constraint aggregates its pairs with
        a smooth maximum, which over many knots' copies would overestimate the deepest
        penetration and reject poses that are clear. The midpoint is an auxiliary pose tied
        linearly to its two knots, and the clearance covers the straight path between those
        samples (see ``fixed_clearance``).
        """
        scene, prog, X = self.scene, self.prog, self.X
        fixed_scene = dc.replace(scene, obstacles=_fixed_obstacles(scene))
        self.fixed_world = World(fixed_scene, robot_copies=1, obstacle_pairs=False,
                                 illustrate=False)
        self.fixed_influence = influence = max(scaled(FIXED_INFLUENCE, self.scale),
                                               0.25 * geometry_extent(scene.robot.geometry))
        self.fixed_margin = fixed_clearance(scene, self._reach(), self.scale)
        c = MinimumDistanceLowerBoundConstraint(
            self.fixed_world.plant, self.fixed_margin, self.fixed_world.plant_context,
            None, influence)
        qidx = self.fixed_world.robot_q_indices()[0]
        self.fixed_constraint = []
        self.midpoints = prog.NewContinuousVariables(self.L, 3, "mid")
        self._fixed_ties = []
        for k in range(self.L):
            self._fixed_ties.append(
                add_interpolated_pose(prog, self.midpoints[k], X[k], X[k + 1], 0.5))
            for pose in (X[k + 1], self.midpoints[k]):
                qvars = np.empty(3, dtype=object)
                qvars[qidx] = pose
                self.fixed_constraint.append(prog.AddConstraint(c, qvars))

    # --------------------------------------------------------------------------------------------
    def solver_options(self, name: str, *, cold: bool = False) -> SolverOptions:
        opts = SolverOptions()
        o = self.options
        if name == "snopt":
            sid = self._snopt.id()
            opts.SetOption(sid, "Major optimality tolerance", o.optimality_tolerance)
            opts.SetOption(sid, "Major feasibility tolerance", self.feasibility_tol * 0.1)
            opts.SetOption(sid, "Major iterations limit",
                           int(o.major_iterations * (5 if cold else 1)))
            opts.SetOption(sid, "Verify level", -1)  # the gradients are tested, not re-checked
        else:
            sid = self._ipopt.id()
            opts.SetOption(sid, "tol", float(o.optimality_tolerance))
            opts.SetOption(sid, "constr_viol_tol", float(self.feasibility_tol * 0.1))
            opts.SetOption(sid, "max_iter", int(o.major_iterations * (3 if cold else 2)))
            opts.SetOption(sid, "print_level", 0)
            opts.SetOption(sid, "hessian_approximation", "limited-memory")
        return opts

    def rti_solver(self) -> RtiSolver:
        """The Gauss-Newton QP solver of this program (built on first use)."""
        if self._rti is None:
            self._rti = RtiSolver(self, self.options.rti)
        return self._rti

    def set_initial_state(self, x: np.ndarray) -> None:
        self.initial_state.evaluator().set_bounds(x, x)
        if self.fixed_constraint is not None:
            self._fixed_near = self._fixed_in_reach(x)

    def _fixed_in_reach(self, x: np.ndarray) -> bool:
        """Whether the fixed-geometry constraint can be anything but zero over a horizon from x:
        whether fixed geometry (the walls too, for a robot that is not a centred disc, whose
        workspace bounds are not exact) lies within L reach + R + influence of x (R the robot's
        extent; the obstacles by their bounding circles), the farthest a knot's shapes get
        from x, plus the distance beyond which the constraint ignores a pair."""
        reach = (self.L * self._reach() + geometry_extent(self.scene.robot.geometry)
                 + self.fixed_influence)
        xmin, xmax, ymin, ymax = self.scene.workspace
        if not self.disc_robot and min(x[0] - xmin, xmax - x[0], x[1] - ymin,
                                       ymax - x[1]) <= reach:
            return True
        return any(math.hypot(x[0] - o.pose[0], x[1] - o.pose[1]) - geometry_extent(o.geometry)
                   <= reach for o in _fixed_obstacles(self.scene))

    def _fixed_in_program(self, on: bool) -> None:
        """Put the fixed-geometry constraint and its midpoint ties in the program, or take them
        out: a step that no fixed geometry can reach solves the program of a scene without
        it (its midpoints left as variables no cost or constraint uses)."""
        if self.fixed_constraint is None or on == self._fixed_on:
            return
        for b in self._fixed_ties + self.fixed_constraint:
            if on:
                self.prog.AddConstraint(b)
            else:
                self.prog.RemoveConstraint(b)
        self._fixed_on = on

    def guess(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The decision vector with states X, controls U (and the step midpoints between X)."""
        if self._guess_index is None:  # positions of X, U, midpoints in the decision vector
            parts = [self.X, self.U]
            if self.fixed_constraint is not None:
                parts.append(self.midpoints)
            self._guess_index = [self.prog.FindDecisionVariableIndices(v.reshape(-1))
                                 for v in parts]
        g = np.zeros(self.prog.num_vars())
        values = [X, U, (X[:-1] + X[1:]) / 2]
        for index, v in zip(self._guess_index, values, strict=False):
            g[index] = np.asarray(v, float).reshape(-1)
        return g

    def cold_guess(self, x: np.ndarray) -> np.ndarray:
        """A guess from scratch, zero controls: the straight line from x towards the goal at
        the largest speed; or, when fixed geometry constrains the robot, staying at x (a line
        through a fixed wall is a guess SNOPT cannot recover feasibility from)."""
        L = self.L
        reach = self._reach()
        d = self.goal[:2] - x[:2]
        dist = float(np.hypot(*d))
        X = np.tile(x, (L + 1, 1))
        line = X.copy()
        if dist > 0:
            s = np.minimum(np.arange(L + 1) * reach, dist) / dist
            line[:, :2] = x[:2] + s[:, None] * d
        # For a disc robot, stay only when the line itself runs into fixed geometry: fixed
        # obstacles away from it must not change the guess (nor, through it, the plan).
        if dist > 0 and (self.fixed_constraint is None or (
                self.disc_robot and all(self.admissible(p) for p in line))):
            X = line
            # Bend the line slightly to the left: a scene with an obstacle centred exactly on
            # the straight line is a saddle of the overlap penalty (no lateral gradient), and
            # the solver would drive through its centre.
            left = np.array([-d[1], d[0]]) / dist
            bend = scaled(SYMMETRY_BREAK, self.scale)
            X[:, :2] += bend * np.sin(np.pi * np.arange(L + 1) / L)[:, None] * left
        return self.guess(X, np.zeros((L, self.n_u)))

    def stay_guess(self, x: np.ndarray) -> np.ndarray:
        """Every knot at x, zero controls: feasible whenever x is."""
        return self.guess(np.tile(x, (self.L + 1, 1)), np.zeros((self.L, self.n_u)))

    def _reach(self) -> float:
        """Largest distance the robot can cover in one step."""
        return step_reach(self.system, self.scene.robot.time_step)

    def solve(self, guess: np.ndarray, solver: str, *, cold: bool = False
              ) -> MathematicalProgramResult:
        # The rti solver reads the program's bindings: it always sees the whole program.
        self._fixed_in_program(solver == "rti" or self._fixed_near)
        if solver == "rti":
            return self.rti_solver().solve(guess, cold=cold)
        s = self._snopt if solver == "snopt" else self._ipopt
        with self._unit_seeded(solver):
            return s.Solve(self.prog, guess, self.solver_options(solver, cold=cold))

    def _unit_seeded(self, solver: str):
        """The overlap penalty told that this solve seeds its poses with the unit gradient
        (``OverlapPenalty.unit_seed``): IPOPT always does, SNOPT unless the program scales
        variables."""
        if self.overlap is None:
            return contextlib.nullcontext()
        return self.overlap.unit_seeded(solver == "ipopt" or not self.prog.GetVariableScaling())

    def usable(self, result: MathematicalProgramResult, solver: str) -> tuple[bool, str, int]:
        """Whether a solve gives a usable plan: an accepted status and satisfied constraints."""
        if solver == "rti":
            return result.is_success(), result.status, result.iterations
        if solver == "snopt":
            info = int(result.get_solver_details().info)
            ok = info in SNOPT_ACCEPT
        else:
            # Ipopt::SolverReturn: 0 success, 1 iteration limit (the real-time-style early
            # stop), 4 stopped at an acceptable point.
            info = int(result.get_solver_details().status)
            ok = result.is_success() or info in IPOPT_ACCEPT
        status = result.get_solution_result().name
        sol = result.GetSolution()
        if not np.all(np.isfinite(sol)):
            return False, status + " (non-finite solution)", info
        if not math.isfinite(result.get_optimal_cost()):
            return False, status + " (non-finite objective)", info
        if ok and not result.is_success():
            # An early stop (iteration limit) still gives a usable first control: the executed
            # step comes from the system itself, and ``admissible`` guards fixed geometry.
            feasible = self.prog.CheckSatisfied(self.dynamics, sol, self.feasibility_tol)
            if not feasible:
                status += " (constraints not yet satisfied)"
                if solver == "snopt" and info in SNOPT_NEEDS_FEASIBLE:
                    ok = False
        return ok, status, info

    def admissible(self, x: np.ndarray) -> bool:
        """Whether the robot at x is inside the workspace and clear of fixed geometry."""
        xmin, xmax, ymin, ymax = self.scene.workspace
        if not (xmin <= x[0] <= xmax and ymin <= x[1] <= ymax):
            return False
        if self.fixed_constraint is None:
            return True
        self.fixed_world.set_robot_pose(x)
        return all(c.distance >= 0.0 for c in self.fixed_world.robot_contacts(0.0))


class Start(enum.Enum):
    """Where a step solve starts from (its suffix in the step record's attempts)."""

    #: the previous plan shifted by one sample.
    WARM = ""
    #: the straight line towards the goal (``cold_guess``), with a larger iteration limit.
    COLD = "-cold"
    #: every knot at the current state (``stay_guess``), with a larger iteration limit.
    STAY = "-stay"


@dc.dataclass(frozen=True)
class Attempt:
    """One rung of the attempt ladder: a solver and a starting point."""

    solver: str
    start: Start

    def label(self) -> str:
        return f"{self.solver}{self.start.value}"


def attempt_ladder(primary: str) -> tuple[Attempt, ...]:
    """The solves tried at one step, in order, until one is usable: warm, cold and staying
    starts with the primary solver, then a staying start with the other one."""
    if primary == "rti":  # then SNOPT (warm, cold, from rest), then IPOPT from rest
        return (Attempt("rti", Start.WARM), *attempt_ladder("snopt"))
    other = "ipopt" if primary == "snopt" else "snopt"
    return (Attempt(primary, Start.WARM), Attempt(primary, Start.COLD),
            Attempt(primary, Start.STAY), Attempt(other, Start.STAY))


@dc.dataclass
class StepSolve:
    """The outcome of one step's attempt ladder: the record, and the plan when one was usable
    (X: (L+1) x 3 states, U: L x n_u controls)."""

    record: StepRecord
    X: np.ndarray | None = None
    U: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.U is not None


def solve_step(rhp: RecedingHorizonProgram, k: int, x: np.ndarray, guess: np.ndarray,
               ladder: tuple[Attempt, ...]) -> StepSolve:
    """Solve the step at state x: the attempts of ``ladder`` in order until one is usable."""
    rhp.set_initial_state(x)
    attempts: list[str] = []
    t0 = time.perf_counter()
    ev0 = rhp.overlap.evaluations if rhp.overlap else 0
    found = None
    for attempt in ladder:
        start = attempt.start
        g = (guess if start is Start.WARM else
             rhp.stay_guess(x) if start is Start.STAY else rhp.cold_guess(x))
        try:
            res = rhp.solve(g, attempt.solver, cold=start is not Start.WARM)
        except (RuntimeError, ValueError) as e:
            attempts.append(f"{attempt.label()}: error {e}")
            continue
        ok, st, info = rhp.usable(res, attempt.solver)
        attempts.append(f"{attempt.label()}: {st} ({info})")
        if ok:
            found = (attempt.solver, st, info, res)
            break
    wall_ms = (time.perf_counter() - t0) * 1e3
    evals = (rhp.overlap.evaluations - ev0) if rhp.overlap else 0
    scale = rhp.overlap.scale if rhp.overlap else 1.0
    if found is None:
        return StepSolve(StepRecord(k, "none", "failed", -1, wall_ms, evals, attempts, scale))
    solver, st, info, res = found
    return StepSolve(StepRecord(k, solver, st, info, wall_ms, evals, attempts, scale),
                     X=res.GetSolution(rhp.X), U=res.GetSolution(rhp.U))


@dc.dataclass
class _Loop:
    """State of the planning loop between steps."""

    x: np.ndarray
    guess: np.ndarray
    traj: list[np.ndarray] = dc.field(default_factory=list)
    controls: list[np.ndarray] = dc.field(default_factory=list)
    records: list[StepRecord] = dc.field(default_factory=list)
    failed_in_row: int = 0
    #: the last usable plan's controls, shifted by one at every failed step.
    plan_U: np.ndarray | None = None
    status: PlanningStatus = "step_cap"
    message: str = ""
    #: the global guide route (``mdmp_drake.guide``).
    guide: Guide | RouteFollower | None = None
    #: a final turn on arrival at the goal's position failed; not tried again until the robot
    #: has left that position (the stall check still tries it and reports the cause).
    turn_refused: bool = False


def plan(scene: Scene, *, options: PlanningOptions | None = None,
         progress: Callable[[int, np.ndarray], None] | None = None,
         program: RecedingHorizonProgram | None = None) -> PlanningResult:
    """Run the planning phase on ``scene``: at every step, solve the receding-horizon program
    (``solve_step``), apply the first control through the system (``_apply``), and check for a
    stall (``_check_stall``).

    Args:
        scene: a validated scene.
        options: solver settings.
        progress: called after every step with (k, x_k).
        program: a prebuilt RecedingHorizonProgram (to reuse or customise one).

    Returns:
        the executed trajectory with controls, times, per-step solver records and, for every
        touched obstacle (by name), its overlaps along the continuous path.
    """
    t_start = time.perf_counter()
    options = options or PlanningOptions()
    rhp = program if program is not None else RecedingHorizonProgram(scene, options=options)
    ladder = attempt_ladder(options.solver or scene.planner.solver)
    if ladder[0].solver == "rti":
        rhp.rti_solver()
    x0 = np.asarray(scene.start, float)
    loop = _Loop(x=x0, guess=rhp.cold_guess(x0), traj=[x0.copy()],
                 guide=guide_for(scene, options.route))
    lookahead = rhp.L * rhp._reach()
    for k in range(scene.planner.max_steps if _reachable(rhp, loop) else 0):
        if goal_reached(scene, loop.x):
            loop.status = "reached"
            break
        rhp.set_target(loop.guide.target(loop.x, lookahead))
        sol = solve_step(rhp, k, loop.x, loop.guess, ladder)
        loop.records.append(sol.record)
        if not _apply(rhp, loop, sol, options):
            break
        if progress is not None:
            progress(k, loop.x)
        if _check_stall(rhp, loop, options, sol.record.overlap_scale):
            break
    else:
        if goal_reached(scene, loop.x):
            loop.status = "reached"
    _final_message(scene, loop)
    T = np.array(loop.traj)
    return PlanningResult(
        trajectory=T, controls=np.array(loop.controls).reshape(-1, rhp.n_u),
        times=np.arange(len(T)) * scene.robot.time_step, reached_goal=loop.status == "reached",
        status=loop.status, message=loop.message, steps=loop.records,
        overlaps=path_overlaps(scene, T, pairs=rhp.overlap.robot_pairs if rhp.overlap else None),
        wall_s=time.perf_counter() - t_start)


def _apply(rhp: RecedingHorizonProgram, loop: _Loop, sol: StepSolve,
           options: PlanningOptions) -> bool:
    """Apply the step's first control (or, after a failed solve, the previous plan's next one)
    through the system's own step, and set the next guess. False when planning must stop."""
    x, k = loop.x, sol.record.k
    Xs, Us = sol.X, sol.U
    if sol.ok:
        loop.failed_in_row = 0
        loop.plan_U = Us
        u = np.clip(Us[0], rhp.u_lower, rhp.u_upper)
    else:
        loop.failed_in_row += 1
        if loop.failed_in_row > options.max_failed_steps or loop.plan_U is None:
            loop.status = "solver_failure"
            loop.message = (f"the step solve failed {loop.failed_in_row} times in a row at step "
                            f"{k} (state {np.round(x, 3).tolist()}): "
                            f"{'; '.join(sol.record.attempts)}")
            return False
        loop.plan_U = np.vstack([loop.plan_U[1:], loop.plan_U[-1:]])
        u = np.clip(loop.plan_U[0], rhp.u_lower, rhp.u_upper)
    x_next = np.asarray(step(rhp.system, x, u), float)
    if np.all(np.isfinite(x_next)) and not rhp.admissible(x_next):
        # The plan's first control would hit fixed geometry: stay instead.
        u = np.clip(np.zeros(rhp.n_u), rhp.u_lower, rhp.u_upper)
        x_next = np.asarray(step(rhp.system, x, u), float)
        sol.record.attempts.append("first control rejected (fixed geometry): stay")
        Xs = None
    loop.x = x_next
    if not np.all(np.isfinite(x_next)):
        loop.status = "solver_failure"
        loop.message = f"the state became non-finite at step {k}"
        return False
    loop.traj.append(x_next.copy())
    loop.controls.append(u)
    if Xs is not None:
        Xn = np.vstack([Xs[1:], Xs[-1:]])
        Xn[0] = x_next
        loop.guess = rhp.guess(Xn, np.vstack([Us[1:], Us[-1:]]))
    else:
        loop.guess = rhp.cold_guess(x_next)
    return True


#: How many times shorter the stall window is once the overlap penalty has been halved.
STALL_RECHECK = 4


def _check_stall(rhp: RecedingHorizonProgram, loop: _Loop, options: PlanningOptions,
                 scale: float) -> bool:
    """Stall detection: too little progress towards the goal over the window. The overlap
    penalty is a preference, not a constraint: halve it, and at last drop it; only when the
    robot stalls with no penalty at all (fixed geometry, control limits) is it a failure (True).
    When the goal lies in a movable obstacle (the robot must overlap it there), the penalty once
    halved is looked at again over a window STALL_RECHECK times shorter (the same least
    progress per step) and cut by that factor: the robot held at the obstacle's edge would
    otherwise wait a whole window per halving. So is a robot closer to the goal than it can
    drive in that shorter window (``_goal_near``), from its first stall check on: only an
    obstacle's penalty holds it there, and a whole window's wait would spend steps the step cap
    may not have. A robot that stands at the goal's position with its heading off turns in
    place at once when waiting for a window would leave too few steps for the turn
    (``_turn_on_arrival``).
    """
    if _turn_on_arrival(rhp, loop, options, scale):
        return True
    w = options.stall_window
    recheck = 0.0 < scale and ((scale < 1.0 and loop.guide.goal_in_movable)
                               or _goal_near(rhp, loop, options))
    if recheck:
        w = max(1, w // STALL_RECHECK)
    if len(loop.traj) <= w or not all(r.overlap_scale == scale for r in loop.records[-w:]):
        return False
    before, now = loop.guide.distance(loop.traj[-1 - w], loop.x)
    if before - now >= scaled(options.stall_progress, rhp.scale) * w / options.stall_window:
        return False
    tol = rhp.scene.planner.goal_tolerance
    # The guide's distance is a route length on its grid where the goal is out of its sight:
    # at the goal's position means the straight distance too.
    straight = math.hypot(*(loop.x[:2] - rhp.goal[:2]))
    if now <= tol and straight <= tol:
        return _turn_at_goal(rhp, loop, scale)
    if rhp.overlap is None or scale == 0.0:
        loop.status = "stalled"
        loop.message = (f"no progress towards the goal for {w} steps at "
                        f"{np.round(loop.x, 3).tolist()}, {max(now, straight):.3f} m from the "
                        f"goal, with no overlap penalty left; {_route_note(loop)}")
        return True
    half = scale / (STALL_RECHECK if recheck else 2.0)
    rhp.overlap.scale = half if half >= options.min_overlap_scale else 0.0
    return False


def _goal_near(rhp: RecedingHorizonProgram, loop: _Loop, options: PlanningOptions) -> bool:
    """Whether the goal is closer (along the guide) than the robot can drive in a stall window
    STALL_RECHECK times shorter, the robot not yet on the goal's position (there the receding
    horizon converges the heading, and a whole window ends in the final turn)."""
    _, now = loop.guide.distance(loop.x, loop.x)
    return (rhp.scene.planner.goal_tolerance < now
            <= max(1, options.stall_window // STALL_RECHECK) * rhp._reach())


def _final_message(scene: Scene, loop: _Loop) -> None:
    goal = np.asarray(scene.goal, float)
    if loop.status == "step_cap":
        loop.message = (f"the step cap planner.max_steps={scene.planner.max_steps} was reached "
                        f"at {np.round(loop.x, 3).tolist()}, "
                        f"{np.hypot(*(loop.x[:2] - goal[:2])):.3f} m from the goal")
    elif loop.status == "reached":
        note = f" ({loop.message})" if loop.message else ""
        loop.message = f"reached the goal in {counted(len(loop.controls), 'step')}{note}"


def _route_note(loop: _Loop) -> str:
    """What the guide's search says of the goal from the robot's state."""
    if not loop.guide.reachable(loop.x):
        return ("the goal is unreachable: no route through the fixed geometry and the walls "
                "joins the robot to it (guide grid search)")
    return (f"a route of {loop.guide.route_length(loop.x):.2f} m (cost) through the fixed "
            "geometry exists, but the planner could not follow it (control limits or a "
            "passage narrower than the robot's turning needs)")


def _reachable(rhp: RecedingHorizonProgram, loop: _Loop) -> bool:
    """False (with the cause in ``loop``) when the guide proves the goal unreachable from the
    start, or the goal's heading is out of the robot model's reach."""
    if not loop.guide.reachable(loop.x):
        loop.status = "stalled"
        loop.message = _route_note(loop)
        return False
    return _heading_reachable(rhp, loop)


def _heading_reachable(rhp: RecedingHorizonProgram, loop: _Loop) -> bool:
    """False (with the cause in ``loop``) when the goal's heading is out of tolerance of the
    start's and no input of the robot system changes the heading (the point model)."""
    p, x = rhp.scene.planner, loop.x
    err = abs(wrap_angle(x[2] - rhp.goal[2]))
    if p.goal_angle_tolerance >= math.pi or err <= p.goal_angle_tolerance:
        return True
    if not heading_fixed(rhp.system, x):
        return True
    loop.status = "stalled"
    loop.message = (f"the goal's heading is out of reach: the robot model keeps its heading "
                    f"({x[2]:.4f} rad at the start, {err:.4f} rad from the goal's, tolerance "
                    f"planner.goal_angle_tolerance={p.goal_angle_tolerance:g})")
    return False


#: Largest motion (m) of a robot point between two fixed-geometry checks of a final turn (scaled
#: with the robot, as FIXED_MARGIN: ``RecedingHorizonProgram.margin``).
TURN_CHECK_SPACING = FIXED_MARGIN


def _turn_clear(rhp: RecedingHorizonProgram, x: np.ndarray) -> bool:
    """Whether the robot at x keeps the program's margin (FIXED_MARGIN at its scale) from
    fixed geometry and the walls."""
    if rhp.fixed_constraint is None:
        return True  # a centred disc: the workspace bounds are exact and turning moves nothing
    rhp.fixed_world.set_robot_pose(x)
    return all(c.distance >= rhp.margin for c in rhp.fixed_world.robot_contacts(rhp.margin))


def _turn_on_arrival(rhp: RecedingHorizonProgram, loop: _Loop, options: PlanningOptions,
                     scale: float) -> bool:
    """The robot stands within planner.goal_tolerance of the goal's position (its heading off,
    or the loop would have ended). The receding horizon may still converge the heading itself
    (its plans keep the overlaps in their cost, a turn in place does not), and a stall window
    at the goal's position ends in the final turn; but when the steps left under
    planner.max_steps are fewer than the turn's plus a stall window, the step cap would come
    first: the final turn starts at once. True (planning ends, reached) when it reaches the
    goal heading; a turn that does not (blocked, too few steps, a model that cannot turn in
    place) changes nothing, and is not tried again until the robot leaves the position."""
    if math.hypot(*(loop.x[:2] - rhp.goal[:2])) > rhp.scene.planner.goal_tolerance:
        loop.turn_refused = False
        return False
    if loop.turn_refused:
        return False
    need = turn_steps(rhp.system, loop.x, float(rhp.goal[2]))
    if need is None or rhp.scene.planner.max_steps - len(loop.controls) - need \
            >= options.stall_window:
        return False  # time enough for the receding horizon and a stall window
    turn, wall_ms = _final_turn(rhp, loop.x, len(loop.controls))
    if not turn.ok:
        loop.turn_refused = True
        return False
    _record_turn(rhp, loop, turn, wall_ms, scale)
    return True


def _final_turn(rhp: RecedingHorizonProgram, x: np.ndarray, steps_done: int
                ) -> tuple[Turn, float]:
    """The final turn in place from x within the steps left, and its wall time per step (ms)."""
    scene = rhp.scene
    t0 = time.perf_counter()
    extent = max(geometry_extent(scene.robot.geometry), 1e-6)
    turn = final_turn(rhp.system, x, float(rhp.goal[2]),
                      max_steps=scene.planner.max_steps - steps_done,
                      spacing=scaled(TURN_CHECK_SPACING, rhp.scale) / extent,
                      clear=lambda q: _turn_clear(rhp, q))
    return turn, (time.perf_counter() - t0) * 1e3 / max(1, len(turn.states))


def _record_turn(rhp: RecedingHorizonProgram, loop: _Loop, turn: Turn, wall_ms: float,
                 scale: float) -> None:
    """The turn's steps onto the executed path; the loop's status and message from it."""
    scene = rhp.scene
    for xs, u in zip(turn.states, turn.controls, strict=True):
        loop.records.append(StepRecord(len(loop.controls), "turn", "final turn in place", 0,
                                       wall_ms, 0, [], scale))
        loop.traj.append(xs)
        loop.controls.append(u)
    loop.x = loop.traj[-1]
    loop.status = "reached" if turn.ok and goal_reached(scene, loop.x) else "stalled"
    dist = math.hypot(*(loop.x[:2] - rhp.goal[:2]))
    tol = scene.planner.goal_tolerance
    if loop.status == "reached":
        loop.message = turn.message
    elif dist > tol:  # the heading may be right: the position is what failed
        loop.message = (f"stopped {dist:.3f} m from the goal's position, outside "
                        f"planner.goal_tolerance={tol:g}, after {turn.message}")
    else:
        loop.message = (f"at the goal's position ({dist:.3f} m away) with the heading "
                        f"{abs(wrap_angle(loop.x[2] - rhp.goal[2])):.4f} rad off: "
                        f"{turn.message}")


def _turn_at_goal(rhp: RecedingHorizonProgram, loop: _Loop, scale: float) -> bool:
    """The robot stalls at the goal's position with its heading off: finish with a final turn
    in place (``mdmp_drake.terminal``). Ends planning (True), reached or with the cause."""
    turn, wall_ms = _final_turn(rhp, loop.x, len(loop.controls))
    _record_turn(rhp, loop, turn, wall_ms, scale)
    return True
