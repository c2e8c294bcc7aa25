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
(an explicit failure). When a solve fails, the planner retries from a cold start, then with the
other solver, then falls back to the previous plan's next control; when the robot stops making
progress it halves the overlap weights (a continuation) so that it can push through.
"""

import dataclasses as dc
import math
import time
from collections.abc import Callable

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

from mdmp_drake.overlap import MIN_LEVER, OverlapPenalty
from mdmp_drake.scene import Disc, Scene
from mdmp_drake.systems import RobotParams, discrete_step_expressions, make_robot, step
from mdmp_drake.world import OBSTACLE, World, geometry_extent

#: Clearance the planner keeps from fixed geometry and the walls, in meters. The verifier accepts
#: touching; this margin absorbs the solver's constraint tolerance and the deviation of the
#: straight path between two knots from the knots themselves.
FIXED_MARGIN = 2e-3
#: SNOPT infos accepted as a usable step: 1 optimal; 31/32 iteration limits (the real-time-
#: iteration early stop: the plan keeps improving over the following steps); 3 (requested
#: accuracy not reached) and 41 (no further improvement) only with the dynamics satisfied.
SNOPT_ACCEPT = {1, 3, 31, 32, 41}
SNOPT_NEEDS_FEASIBLE = {3, 41}
#: Ipopt::SolverReturn values accepted as a usable step (see ``usable``).
IPOPT_ACCEPT = {0, 1, 4}
#: Lateral bend of the cold-start guess, in meters (see ``cold_guess``).
SYMMETRY_BREAK = 1e-3
#: Largest dynamics / bound residual of an accepted step.
FEASIBILITY_TOL = 1e-5


class PlanningError(RuntimeError):
    """The planning phase could not run (bad model, solver missing)."""


@dc.dataclass
class PlanningOptions:
    """Solver settings of the planning phase (scene-independent).

    Attributes:
        solver: "snopt" or "ipopt"; None takes the scene's planner.solver.
        major_iterations: SNOPT major iteration limit per step (IPOPT: max_iter). A small limit
            with the warm start is a real-time-iteration scheme: the plan is refined over steps.
        optimality_tolerance: SNOPT major optimality tolerance (IPOPT: tol).
        stall_window: steps over which progress towards the goal is measured.
        stall_progress: least progress (m) over the window before the overlap weights are halved.
        min_overlap_scale: below this overlap-weight scale the penalty is dropped altogether.
        max_failed_steps: consecutive failed solves before giving up.
    """

    solver: str | None = None
    major_iterations: int = 5
    optimality_tolerance: float = 1e-2
    stall_window: int = 20
    stall_progress: float = 0.05
    min_overlap_scale: float = 1e-3
    max_failed_steps: int = 10


@dc.dataclass
class StepRecord:
    """Solver statistics of one receding-horizon step."""

    k: int
    solver: str
    status: str
    info: int
    wall_ms: float
    evaluations: int
    attempts: list[str]
    overlap_scale: float


@dc.dataclass
class ObstacleOverlap:
    """Overlaps of one obstacle along the executed path.

    Attributes:
        index: index into scene.obstacles.
        y: max |md| (m); for a rotate obstacle, the rotation (rad) clearing it to first order.
        depth: max |md| in meters (for every mode).
        direction: unit push direction (x, y) at the deepest overlap; for rotate, [sign].
        state: robot state at the deepest overlap.
        s: path parameter (fractional state index) of the deepest overlap.
        profile: [(s, md)] at every sample where the robot touches the obstacle.
    """

    index: int
    y: float
    depth: float
    direction: list[float]
    state: list[float]
    s: float
    profile: list[tuple[float, float]]


@dc.dataclass
class PlanningResult:
    """Output of the planning phase."""

    trajectory: np.ndarray
    controls: np.ndarray
    times: np.ndarray
    reached_goal: bool
    status: str  # "reached" | "step_cap" | "stalled" | "solver_failure"
    message: str
    steps: list[StepRecord]
    overlaps: dict[int, ObstacleOverlap]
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
#: verifier then reports.
NON_DISC_GAP_CAP = 5e-3


def fixed_clearance(scene: Scene, reach: float) -> float:
    """Clearance from fixed geometry at the planner's samples (knots and step midpoints, at most
    reach / 2 apart). For a robot that is one centred disc of radius r, the straight path between
    two samples c apart stays within the sagitta r - sqrt(r^2 - (c/2)^2) of the samples' discs;
    otherwise the gap is capped at NON_DISC_GAP_CAP."""
    from mdmp_drake.world import centred_disc_radius

    c = reach / 2
    r = centred_disc_radius(scene.robot.geometry)
    if r is not None:
        gap = r - math.sqrt(max(r * r - (c / 2) ** 2, 0.0)) if c / 2 < r else c / 2
    else:
        gap = NON_DISC_GAP_CAP
    return FIXED_MARGIN + gap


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


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def goal_reached(scene: Scene, x: np.ndarray) -> bool:
    g = scene.goal
    p = scene.planner
    if math.hypot(x[0] - g[0], x[1] - g[1]) > p.goal_tolerance:
        return False
    return p.goal_angle_tolerance >= math.pi or abs(_wrap(x[2] - g[2])) <= p.goal_angle_tolerance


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
        L = scene.planner.horizon
        self.L = L
        n_u = self.system.num_inputs()
        self.n_u = n_u
        prog = MathematicalProgram()
        self.prog = prog
        self.X = prog.NewContinuousVariables(L + 1, 3, "x")
        self.U = prog.NewContinuousVariables(L, n_u, "u")
        X, U = self.X, self.U

        # Dynamics from the LeafSystem's symbolic form, one 3-row constraint per sample.
        xs, us, f = discrete_step_expressions(self.system)
        self.dynamics = []
        for k in range(L):
            sub = {xs[i]: X[k, i] for i in range(3)} | {us[j]: U[k, j] for j in range(n_u)}
            formulas = np.array([X[k + 1, i] - f[i].Substitute(sub) == 0 for i in range(3)])
            self.dynamics.append(prog.AddConstraint(formulas))
        self.initial_state = prog.AddBoundingBoxConstraint(np.zeros(3), np.zeros(3), X[0])

        lo, hi = self.system.control_lower(), self.system.control_upper()
        self.u_lower, self.u_upper = lo, hi
        prog.AddBoundingBoxConstraint(np.tile(lo, L), np.tile(hi, L), U.reshape(-1))

        # Workspace: bounds on the robot origin; exact for a single centred disc, and a
        # necessary condition otherwise (the fixed-geometry constraint below does the rest).
        xmin, xmax, ymin, ymax = scene.workspace
        geo = scene.robot.geometry
        disc_robot = (len(geo) == 1 and isinstance(geo[0], Disc)
                      and geo[0].offset[0] == 0 and geo[0].offset[1] == 0)
        self.disc_robot = disc_robot
        shrink = geo[0].radius + FIXED_MARGIN if disc_robot else 0.0
        lo_x = np.array([xmin + shrink, ymin + shrink, -np.inf])
        hi_x = np.array([xmax - shrink, ymax - shrink, np.inf])
        if np.all(lo_x[:2] < hi_x[:2]):
            prog.AddBoundingBoxConstraint(np.tile(lo_x, L), np.tile(hi_x, L), X[1:].reshape(-1))

        # Costs: control effort, goal terms, overlap penalty.
        w = scene.weights
        if len(w.M_u) != n_u:
            raise PlanningError(f"weights.M_u has {len(w.M_u)} entries but the robot system "
                                f"{type(self.system).__name__} has {n_u} inputs")
        Mu = np.diag(np.asarray(w.M_u, float))
        for k in range(L):
            prog.AddQuadraticCost(2.0 * Mu, np.zeros(n_u), U[k], is_convex=True)
        goal = np.asarray(scene.goal, float)
        self.goal = goal
        delta = w.huber_delta
        for k in range(1, L + 1):
            M = np.asarray(w.M_g if k == L else w.M_x, float)
            if M[0] > 0 or M[1] > 0:
                sq = M[0] * (X[k, 0] - goal[0]) ** 2 + M[1] * (X[k, 1] - goal[1]) ** 2
                prog.AddCost(_pseudo_huber(sq, delta, max(M[0], M[1])))
            if M[2] > 0:
                prog.AddCost(2.0 * M[2] * (1.0 - sym_cos(X[k, 2] - goal[2])))

        movable = [o for o in scene.obstacles if o.mode != "fixed"]
        self.overlap = None
        if movable:
            self.overlap_world = World(scene, robot_copies=L, obstacle_pairs=False,
                                       robot_fixed_pairs=False)
            self.overlap = OverlapPenalty(scene, self.overlap_world)
            self.overlap_cost = prog.AddCost(self.overlap, X[1:].reshape(-1))

        # Fixed geometry and walls: a hard minimum-distance constraint, unless the workspace
        # bounds above are already exact.
        # Fixed obstacles wholly outside the workspace can never touch the robot: pruned.
        fixed = [o for o in scene.obstacles if o.mode == "fixed" and _reaches_workspace(o, scene)]
        self.fixed_constraint = None
        if fixed or not disc_robot:
            fixed_scene = dc.replace(scene, obstacles=fixed)
            # One constraint per knot on a one-robot plant: the constraint aggregates its pairs
            # with a smooth maximum, which over many knots' copies would overestimate the
            # deepest penetration and reject poses that are clear.
            # The robot is checked at every knot and at the midpoint of every step (an
            # auxiliary pose tied linearly to its two knots), with a clearance that covers the
            # straight path between those samples (see ``fixed_clearance``).
            self.fixed_world = World(fixed_scene, robot_copies=1, obstacle_pairs=False)
            influence = max(0.3, 0.25 * geometry_extent(geo))
            self.fixed_margin = fixed_clearance(scene, self._reach())
            c = MinimumDistanceLowerBoundConstraint(
                self.fixed_world.plant, self.fixed_margin, self.fixed_world.plant_context,
                None, influence)
            qidx = self.fixed_world.robot_q_indices()[0]
            self.fixed_constraint = []
            self.midpoints = prog.NewContinuousVariables(L, 3, "mid")
            A = np.hstack([np.eye(3), -0.5 * np.eye(3), -0.5 * np.eye(3)])
            for k in range(L):
                prog.AddLinearEqualityConstraint(
                    A, np.zeros(3), np.concatenate([self.midpoints[k], X[k], X[k + 1]]))
                for pose in (X[k + 1], self.midpoints[k]):
                    qvars = np.empty(3, dtype=object)
                    qvars[qidx] = pose
                    self.fixed_constraint.append(prog.AddConstraint(c, qvars))

        self._snopt = SnoptSolver()
        self._ipopt = IpoptSolver()

    # --------------------------------------------------------------------------------------------
    def solver_options(self, name: str, *, cold: bool = False) -> SolverOptions:
        opts = SolverOptions()
        o = self.options
        if name == "snopt":
            sid = self._snopt.id()
            opts.SetOption(sid, "Major optimality tolerance", o.optimality_tolerance)
            opts.SetOption(sid, "Major feasibility tolerance", FEASIBILITY_TOL * 0.1)
            opts.SetOption(sid, "Major iterations limit",
                           int(o.major_iterations * (5 if cold else 1)))
            opts.SetOption(sid, "Verify level", -1)  # the gradients are tested, not re-checked
        else:
            sid = self._ipopt.id()
            opts.SetOption(sid, "tol", float(o.optimality_tolerance))
            opts.SetOption(sid, "constr_viol_tol", float(FEASIBILITY_TOL * 0.1))
            opts.SetOption(sid, "max_iter", int(o.major_iterations * (3 if cold else 2)))
            opts.SetOption(sid, "print_level", 0)
            opts.SetOption(sid, "hessian_approximation", "limited-memory")
        return opts

    def set_initial_state(self, x: np.ndarray) -> None:
        self.initial_state.evaluator().set_bounds(x, x)

    def guess(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        g = np.zeros(self.prog.num_vars())
        self.prog.SetDecisionVariableValueInVector(self.X, X, g)
        self.prog.SetDecisionVariableValueInVector(self.U, U, g)
        if self.fixed_constraint is not None:
            self.prog.SetDecisionVariableValueInVector(self.midpoints, (X[:-1] + X[1:]) / 2, g)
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
            X[:, :2] += SYMMETRY_BREAK * np.sin(np.pi * np.arange(L + 1) / L)[:, None] * left
        return self.guess(X, np.zeros((L, self.n_u)))

    def stay_guess(self, x: np.ndarray) -> np.ndarray:
        """Every knot at x, zero controls: feasible whenever x is."""
        return self.guess(np.tile(x, (self.L + 1, 1)), np.zeros((self.L, self.n_u)))

    def _reach(self) -> float:
        """Largest distance the robot can cover in one step."""
        bound = np.maximum(np.abs(self.u_lower), np.abs(self.u_upper))
        bound = np.where(np.isfinite(bound), bound, 1.0)
        planar = float(np.linalg.norm(bound[:2]))
        return planar if self.system.is_discrete() else planar * self.scene.robot.time_step

    def solve(self, guess: np.ndarray, solver: str, *, cold: bool = False
              ) -> MathematicalProgramResult:
        s = self._snopt if solver == "snopt" else self._ipopt
        return s.Solve(self.prog, guess, self.solver_options(solver, cold=cold))

    def usable(self, result: MathematicalProgramResult, solver: str) -> tuple[bool, str, int]:
        """Whether a solve gives a usable plan: an accepted status and satisfied constraints."""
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
            feasible = self.prog.CheckSatisfied(self.dynamics, sol, FEASIBILITY_TOL)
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


_ATTEMPT = {False: "", True: "-cold", "stay": "-stay"}


def plan(scene: Scene, *, options: PlanningOptions | None = None,
         progress: Callable[[int, np.ndarray], None] | None = None,
         program: RecedingHorizonProgram | None = None) -> PlanningResult:
    """Run the planning phase on ``scene``.

    Args:
        scene: a validated scene.
        options: solver settings.
        progress: called after every step with (k, x_k).
        program: a prebuilt RecedingHorizonProgram (to reuse or customise one).

    Returns:
        the executed trajectory with controls, times, per-step solver records and, for every
        touched obstacle, its overlaps along the continuous path.
    """
    t_start = time.perf_counter()
    options = options or PlanningOptions()
    rhp = program if program is not None else RecedingHorizonProgram(scene, options=options)
    system = rhp.system
    primary = options.solver or scene.planner.solver
    other = "ipopt" if primary == "snopt" else "snopt"
    x = np.asarray(scene.start, float)
    traj = [x.copy()]
    controls: list[np.ndarray] = []
    records: list[StepRecord] = []
    guess = rhp.cold_guess(x)
    status, message = "step_cap", ""
    failed_in_row = 0
    prev_plan_U = None
    goal = np.asarray(scene.goal, float)

    for k in range(scene.planner.max_steps):
        if goal_reached(scene, x):
            status = "reached"
            break
        rhp.set_initial_state(x)
        attempts = []
        t0 = time.perf_counter()
        ev0 = rhp.overlap.evaluations if rhp.overlap else 0
        plan_ok = False
        for solver_name, cold in ((primary, False), (primary, True), (primary, "stay"),
                                  (other, "stay")):
            g = (guess if not cold else
                 rhp.stay_guess(x) if cold == "stay" else rhp.cold_guess(x))
            try:
                res = rhp.solve(g, solver_name, cold=cold)
            except (RuntimeError, ValueError) as e:
                attempts.append(f"{solver_name}{_ATTEMPT[cold]}: error {e}")
                continue
            ok, st, info = rhp.usable(res, solver_name)
            attempts.append(f"{solver_name}{_ATTEMPT[cold]}: {st} ({info})")
            if ok:
                plan_ok = True
                break
        wall_ms = (time.perf_counter() - t0) * 1e3
        evals = (rhp.overlap.evaluations - ev0) if rhp.overlap else 0
        scale = rhp.overlap.scale if rhp.overlap else 1.0
        if plan_ok:
            Xs = res.GetSolution(rhp.X)
            Us = res.GetSolution(rhp.U)
            u = np.clip(Us[0], rhp.u_lower, rhp.u_upper)
            failed_in_row = 0
            prev_plan_U = Us
            records.append(StepRecord(k, solver_name, st, info, wall_ms, evals, attempts, scale))
        else:
            failed_in_row += 1
            records.append(StepRecord(k, "none", "failed", -1, wall_ms, evals, attempts, scale))
            if failed_in_row > options.max_failed_steps or prev_plan_U is None:
                status = "solver_failure"
                message = (f"the step solve failed {failed_in_row} times in a row at step {k} "
                           f"(state {np.round(x, 3).tolist()}): {'; '.join(attempts)}")
                break
            # Fall back to the previous plan's next control.
            prev_plan_U = np.vstack([prev_plan_U[1:], prev_plan_U[-1:]])
            u = np.clip(prev_plan_U[0], rhp.u_lower, rhp.u_upper)
            Xs = Us = None
        x_next = np.asarray(step(system, x, u), float)
        if np.all(np.isfinite(x_next)) and not rhp.admissible(x_next):
            # The plan's first control would hit fixed geometry: stay instead.
            u = np.clip(np.zeros(rhp.n_u), rhp.u_lower, rhp.u_upper)
            x_next = np.asarray(step(system, x, u), float)
            records[-1].attempts.append("first control rejected (fixed geometry): stay")
            Xs = None
        x = x_next
        if not np.all(np.isfinite(x)):
            status = "solver_failure"
            message = f"the state became non-finite at step {k}"
            break
        traj.append(x.copy())
        controls.append(u)
        if progress is not None:
            progress(k, x)
        if Xs is not None:
            Xn = np.vstack([Xs[1:], Xs[-1:]])
            Xn[0] = x
            guess = rhp.guess(Xn, np.vstack([Us[1:], Us[-1:]]))
        else:
            guess = rhp.cold_guess(x)

        # Stall detection: too little progress towards the goal over the window. The overlap
        # penalty is a preference, not a constraint: halve it, and at last drop it; only when
        # the robot stalls with no penalty at all (fixed geometry, control limits) is it a
        # failure.
        w = options.stall_window
        if len(traj) > w and all(r.overlap_scale == scale for r in records[-w:]):
            before = np.hypot(*(traj[-1 - w][:2] - goal[:2]))
            now = np.hypot(*(x[:2] - goal[:2]))
            if before - now < options.stall_progress:
                if rhp.overlap is None or scale == 0.0:
                    status = "stalled"
                    message = (f"no progress towards the goal for {w} steps at "
                               f"{np.round(x, 3).tolist()}, "
                               f"{now:.3f} m from the goal, with no overlap penalty left; the "
                               "goal is unreachable (fixed geometry or control limits)")
                    break
                half = scale * 0.5
                rhp.overlap.scale = half if half >= options.min_overlap_scale else 0.0
    else:
        if goal_reached(scene, x):
            status = "reached"

    if status == "step_cap":
        message = (f"the step cap planner.max_steps={scene.planner.max_steps} was reached at "
                   f"{np.round(x, 3).tolist()}, "
                   f"{np.hypot(*(x[:2] - goal[:2])):.3f} m from the goal")
    elif status == "reached":
        message = f"reached the goal in {len(controls)} steps"
    T = np.array(traj)
    U = np.array(controls).reshape(-1, rhp.n_u)
    overlaps = path_overlaps(scene, T)
    return PlanningResult(
        trajectory=T, controls=U, times=np.arange(len(T)) * scene.robot.time_step,
        reached_goal=status == "reached", status=status, message=message, steps=records,
        overlaps=overlaps, wall_s=time.perf_counter() - t_start)


#: Spacing of the overlap samples along the executed path: no point of the robot moves more than
#: this between two samples, in meters.
OVERLAP_RESOLUTION = 0.01


def path_samples(trajectory: np.ndarray, extent: float, resolution: float):
    """Samples (s, pose) along the piecewise-linear path so that no robot point moves more than
    ``resolution`` between two samples (``extent``: the robot's radius about its origin)."""
    T = np.asarray(trajectory, float)
    out_s = [0.0]
    out_p = [T[0]]
    for k in range(len(T) - 1):
        d = T[k + 1] - T[k]
        m = math.hypot(d[0], d[1]) + extent * abs(d[2])
        n = max(1, math.ceil(m / resolution))
        for j in range(1, n + 1):
            f = j / n
            out_s.append(k + f)
            out_p.append(T[k] + f * d)
    return np.array(out_s), np.array(out_p)


def path_overlaps(scene: Scene, trajectory: np.ndarray, *,
                  resolution: float = OVERLAP_RESOLUTION) -> dict[int, ObstacleOverlap]:
    """The paper's {md_ij} for every obstacle along the continuous executed path, and y_i."""
    if not any(o.mode != "fixed" for o in scene.obstacles):
        return {}
    world = World(scene, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=False)
    S, P = path_samples(trajectory, geometry_extent(scene.robot.geometry), resolution)
    out: dict[int, ObstacleOverlap] = {}
    best: dict[int, tuple] = {}
    profiles: dict[int, dict[float, float]] = {}
    for s, pose in zip(S, P, strict=True):
        world.set_robot_pose(pose)
        for c in world.robot_contacts(0.0):
            if c.b.kind != OBSTACLE or c.distance >= 0:
                continue
            i = c.b.index
            prof = profiles.setdefault(i, {})
            prof[float(s)] = min(prof.get(float(s), 0.0), c.distance)
            if i not in best or c.distance < best[i][0]:
                best[i] = (c.distance, c.normal.copy(), c.p_b.copy(), pose.copy(), float(s))
    for i, (phi, n, p_b, pose, s) in best.items():
        ob = scene.obstacles[i]
        depth = -phi
        if ob.mode == "rotate":
            r = p_b - np.asarray(ob.pose[:2])
            lever = n[1] * r[0] - n[0] * r[1]  # n . (z x r): push along n per unit rotation
            # A push through the pivot (lever ~ 0) has no first-order rotation: start from a
            # quarter turn (the refinement grows it up to half a turn, beyond which angles
            # repeat, and the polish shrinks it).
            y = min(depth / max(abs(lever), MIN_LEVER), math.pi / 2)
            direction = [1.0 if lever >= 0 else -1.0]
        else:
            y = depth
            direction = [float(n[0]), float(n[1])]
        out[i] = ObstacleOverlap(index=i, y=float(y), depth=float(depth), direction=direction,
                                 state=pose.tolist(), s=s,
                                 profile=sorted(profiles[i].items()))
    return out
