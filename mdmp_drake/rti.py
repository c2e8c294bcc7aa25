"""A real-time-iteration (RTI) step for the receding-horizon program: Gauss-Newton QPs.

The step's problem (``planning.RecedingHorizonProgram``) has a least-squares shape: control
effort ||u||^2_{M_u}, the goal pull, and the overlap terms M_i md^2 = (sqrt(M_i) md)^2; the
dynamics are explicit and smooth; fixed geometry is a distance lower bound. Per receding-horizon
step this module runs one or two Gauss-Newton iterations from the shifted previous plan, as
acados' RTI scheme does, each a dense QP in the controls only (condensing):

- the dynamics x_{k+1} = f(x_k, u_k) are the robot LeafSystem's own step, read symbolically once
  (``systems.discrete_step_expressions``) with their Jacobians A_k = df/dx, B_k = df/du, compiled
  to numpy; the controls are rolled out through f, and the states' first-order change is
  dX_{k+1} = A_k dX_k + B_k dU_k (dX_0 = 0), i.e. dX = G dU;
- the overlap residuals sqrt(M_i) md with their witness-point Jacobians (``overlap``): one
  SceneGraph query per iteration for every knot at once;
- the goal terms with a positive semi-definite (Gauss-Newton) Hessian: the pseudo-Huber term's
  h'(s) times the Hessian of s, and the heading term 2 M (1 - cos e) = (2 sqrt(M) sin(e/2))^2;
- fixed geometry and the walls as linearised distance constraints phi + dphi/dpose dpose >=
  margin at every knot and step midpoint (one query over 2L robot copies), with the planner's
  clearance ``fixed_margin``; the workspace and control bounds; the user's linear constraints and
  linear or quadratic costs on the program's X and U;
- a trust region on dU (a fraction of each control's range) and Levenberg-Marquardt damping.

Each iterate is kept only when it lowers the merit function (the step cost plus a weighted
violation of the constraints) evaluated on the rolled-out states; otherwise a half step is
tried. A step whose QP fails, or that improves nothing, is reported as failed, and the planner
falls back to SNOPT, then IPOPT, then the previous plan. A program with costs or constraints
the QP cannot hold (nonlinear ones a user added) is reported as unsupported: the planner then
uses SNOPT for every step.

The QP (dense, n_u L variables) is solved with DAQP, a dual active-set solver (``qp_solver``
"daqp"), or for comparison with Drake's OSQP or Clarabel on the same dense QP.
"""

import dataclasses as dc
import math
import types
from collections.abc import Callable

import daqp
import numpy as np
from pydrake.solvers import (
    ClarabelSolver,
    MathematicalProgram,
    OsqpSolver,
)
from pydrake.symbolic import Jacobian

from mdmp_drake.overlap import RobotPairs, pose_gradient
from mdmp_drake.scale import scaled
from mdmp_drake.systems import discrete_step_expressions
from mdmp_drake.world import FIXED, WALL, World

#: Weight of the constraint violation (m) in the merit function, per unit of the step cost.
VIOLATION_WEIGHT = 1e3
#: Relative merit increase still counted as no change (round-off of the cost sums).
MERIT_RTOL = 1e-9
#: A QP step this small (in every control) is a converged step, not a non-improving one; for a
#: robot smaller than ``mdmp_drake.scale.REFERENCE_SCALE``, smaller in proportion.
CONVERGED_STEP = 1e-7
QP_SOLVERS = ("daqp", "osqp", "clarabel")
#: Largest difference (m, rad) between a rollout and the previous one shifted that still counts
#: as the same knots (the system's step and its compiled form round differently).
SHIFT_ATOL = 1e-12
#: QPs tried per iteration, the trust region shrinking by 4 after each rejected step.
TRUST_TRIES = 3
#: Smallest trust-region scale (of ``RtiOptions.trust_fraction``).
MIN_RADIUS = 1e-3
#: Variable arrays whose decision-vector positions ``RtiSolver.indices`` keeps.
LOOKUP_SIZE = 8
#: The MathematicalProgram binding lists: those whose extra entries the QP can hold, and the
#: others (a user binding there makes the program unsupported).
LINEAR_LISTS = ("linear_constraints", "linear_equality_constraints", "bounding_box_constraints",
                "linear_costs", "quadratic_costs")
OTHER_LISTS = ("generic_constraints", "generic_costs", "l2norm_costs", "lorentz_cone_constraints",
               "rotated_lorentz_cone_constraints", "quadratic_constraints",
               "positive_semidefinite_constraints", "linear_matrix_inequality_constraints",
               "exponential_cone_constraints", "linear_complementarity_constraints")


def binding_counts(prog: MathematicalProgram) -> dict[str, int]:
    """How many bindings of each kind ``prog`` holds (bindings added later come after these)."""
    return {name: len(getattr(prog, name)()) for name in LINEAR_LISTS + OTHER_LISTS}


@dc.dataclass
class RtiOptions:
    """Settings of the RTI step.

    Attributes:
        iterations: Gauss-Newton iterations (QPs) per warm-started step.
        cold_iterations: iterations from a cold start (the first step, or after a failure).
        trust_fraction: trust region on each control's change per iteration, as a fraction of
            its range (1 for an unbounded control).
        min_decrease: an iteration that lowers the merit by less than this (relative) ends the
            step early (the plan keeps improving over the following steps).
        damping: Levenberg-Marquardt damping added to the QP's Hessian.
        qp_solver: "daqp", "osqp" or "clarabel".
    """

    iterations: int = 2
    cold_iterations: int = 8
    trust_fraction: float = 0.5
    min_decrease: float = 1e-3
    damping: float = 1e-4
    qp_solver: str = "daqp"

    def __post_init__(self):
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(f"qp_solver {self.qp_solver!r}: allowed {', '.join(QP_SOLVERS)}")
        if self.iterations < 1 or self.cold_iterations < 1:
            raise ValueError("iterations and cold_iterations must be at least 1")


#: Drake's ExpressionKinds as functions of a namespace F (numpy's names; ``_SCALAR`` maps them
#: to the math module's for the rollout). Add, Mul, Div, Var and Constant are written inline.
_FUNCTIONS = {"Log": "log", "Abs": "abs", "Exp": "exp", "Sqrt": "sqrt", "Pow": "power",
              "Sin": "sin", "Cos": "cos", "Tan": "tan", "Asin": "arcsin", "Acos": "arccos",
              "Atan": "arctan", "Atan2": "arctan2", "Sinh": "sinh", "Cosh": "cosh",
              "Tanh": "tanh", "Min": "minimum", "Max": "maximum", "Ceil": "ceil",
              "Floor": "floor"}
_SCALAR = types.SimpleNamespace(
    log=math.log, abs=abs, exp=math.exp, sqrt=math.sqrt, power=math.pow, sin=math.sin,
    cos=math.cos, tan=math.tan, arcsin=math.asin, arccos=math.acos, arctan=math.atan,
    arctan2=math.atan2, sinh=math.sinh, cosh=math.cosh, tanh=math.tanh, minimum=min,
    maximum=max, ceil=math.ceil, floor=math.floor)


def _parts(e, names: dict) -> tuple[str, tuple]:
    """A Drake Expression node (its tree read with ``Unapply``) as Python source: a format
    with one ``{}`` per argument, and the arguments."""
    if isinstance(e, float | int):
        return repr(float(e)), ()
    kind = e.get_kind().name
    _, args = e.Unapply()
    if kind == "Constant":
        return repr(float(args[0])), ()
    if kind == "Var":
        return names[args[0].get_id()], ()
    slots = ["{}"] * len(args)
    if kind in ("Add", "Mul"):
        return "(" + (" + " if kind == "Add" else " * ").join(slots) + ")", tuple(args)
    if kind == "Div":
        return "({} / {})", tuple(args)
    if kind in _FUNCTIONS:
        return f"F.{_FUNCTIONS[kind]}({', '.join(slots)})", tuple(args)
    raise ValueError(f"the robot step uses {kind}, which the rti solver cannot compile")


def _tree(e, names: dict, counts: dict) -> tuple:
    """(source, format, argument trees) of a Drake Expression; ``counts`` counts each inner
    node's source."""
    fmt, args = _parts(e, names)
    kids = tuple(_tree(a, names, counts) for a in args)
    src = fmt.format(*(k[0] for k in kids))
    if kids:
        counts[src] = counts.get(src, 0) + 1
    return src, fmt, kids


def _compile(exprs, variables, namespace):
    """One Python function of ``variables`` (positional) returning the Drake Expressions'
    values as a tuple, evaluated with the functions of ``namespace`` (numpy or ``_SCALAR``).
    A subexpression that occurs more than once is evaluated once (the same operations on the
    same values: the same results, to the last bit)."""
    names = {v.get_id(): f"a{j}" for j, v in enumerate(variables)}
    counts: dict[str, int] = {}
    trees = [_tree(e, names, counts) for e in exprs]
    temps: dict[str, str] = {}
    lines: list[str] = []

    def emit(node) -> str:
        src, fmt, kids = node
        if not kids or src in temps:
            return temps.get(src, src)
        text = fmt.format(*(emit(k) for k in kids))
        if counts[src] == 1:
            return text
        temps[src] = f"t{len(temps)}"
        lines.append(f"    {temps[src]} = {text}\n")
        return temps[src]

    body = "".join(emit(t) + ", " for t in trees)
    code = f"def f({', '.join(names.values())}):\n{''.join(lines)}    return ({body})\n"
    scope = {"F": namespace}
    exec(code, scope)
    return scope["f"]


class _Entries:
    """Drake Expressions evaluated elementwise over arrays of their variables' values: the
    constant entries once, the others through one compiled numpy function."""

    def __init__(self, exprs, variables):
        exprs = np.asarray(exprs, dtype=object)
        self.shape = exprs.shape
        flat = exprs.reshape(-1)
        self._vary = np.array([e.get_kind().name != "Constant" for e in flat])
        self._const = np.array([0.0 if v else e.Evaluate() for e, v in zip(flat, self._vary,
                                                                          strict=True)])
        self._f = _compile(flat[self._vary], variables, np) if self._vary.any() else None

    def __call__(self, *columns) -> np.ndarray:
        """(len(columns[0]), *shape) values."""
        m = len(columns[0])
        out = np.empty((m, len(self._const)))
        out[:] = self._const
        if self._f is not None:
            out[:, self._vary] = np.array(self._f(*columns)).T
        return out.reshape(m, *self.shape)


class StepDynamics:
    """The robot LeafSystem's step f(x, u), its rollout and its Jacobians over all knots.

    Args:
        system: the robot system (any LeafSystem ``discrete_step_expressions`` accepts).
    """

    def __init__(self, system):
        xs, us, f = discrete_step_expressions(system)
        self.n_x, self.n_u = len(xs), len(us)
        variables = list(xs) + list(us)
        self._f = _compile(f, variables, _SCALAR)
        self._jac = _Entries(np.hstack([Jacobian(f, xs), Jacobian(f, us)]), variables)

    def rollout(self, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
        """States X (L+1 x n_x) from x0 under the controls U (L x n_u)."""
        f = self._f
        x = np.asarray(x0, float).tolist()
        rows = [x]
        for u in U.tolist():
            x = f(*x, *u)
            rows.append(x)
        return np.array(rows, float).reshape(len(U) + 1, self.n_x)

    def jacobians(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A_k (L x n_x x n_x) and B_k (L x n_x x n_u) at the knots (X[:-1], U)."""
        cols = [X[:-1, i] for i in range(self.n_x)] + [U[:, j] for j in range(self.n_u)]
        J = self._jac(*cols)
        return J[:, :, :self.n_x], J[:, :, self.n_x:]

    @staticmethod
    def condense(A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """G (L x n_x x L n_u) with dX_{k+1} = G[k] dU, from dX_{k+1} = A_k dX_k + B_k dU_k."""
        L, n_x, n_u = B.shape
        G = np.zeros((L, n_x, L * n_u))
        G[0, :, :n_u] = B[0]
        for k in range(1, L):  # the columns of controls after step k stay zero
            c = k * n_u
            np.matmul(A[k], G[k - 1, :, :c], out=G[k, :, :c])
            G[k, :, c:c + n_u] = B[k]
        return G


@dc.dataclass
class RtiResult:
    """The outcome of one RTI step, read like a MathematicalProgramResult by the planner.

    Attributes:
        success: whether the step gives a usable plan.
        status: what happened ("improved in 2 iterations", "QP failed: ...", ...).
        x: the program's decision vector at the returned plan.
        merit: the merit function there (step cost + weighted violation).
        iterations: QPs solved.
    """

    success: bool
    status: str
    x: np.ndarray
    merit: float
    iterations: int
    #: variables (an array of the program's) -> their positions in x
    indices: Callable[[np.ndarray], np.ndarray] | None = dc.field(repr=False, default=None)

    def is_success(self) -> bool:
        return self.success

    def GetSolution(self, variables=None) -> np.ndarray:  # Drake's spelling
        if variables is None:
            return self.x
        v = np.asarray(variables)
        return self.x[self.indices(v)].reshape(v.shape)

    def get_optimal_cost(self) -> float:
        return self.merit


@dc.dataclass
class _Point:
    """A plan (U, X rolled out) with its cost, violation and linearisation data."""

    U: np.ndarray
    X: np.ndarray
    cost: float
    violation: float
    overlap: tuple
    fixed: tuple
    goal: tuple
    #: the program's decision vector at (X, U)
    z: np.ndarray

    @property
    def merit(self) -> float:
        return self.cost + VIOLATION_WEIGHT * self.violation


def _indices(prog: MathematicalProgram, variables) -> np.ndarray:
    """Positions of ``variables`` (any shape) in the program's decision vector."""
    return np.asarray(prog.FindDecisionVariableIndices(np.asarray(variables).reshape(-1)), int)


class _LinearParts:
    """The program's linear constraints and linear/quadratic costs as stacked arrays over its
    decision vector z: rows lb <= A z <= ub, cost 0.5 z'Qz + b'z, and simple bounds on U."""

    def __init__(self, rhp, base: dict[str, int]):
        prog = rhp.prog
        self.unsupported = [f"{name}: {type(b.evaluator()).__name__}" for name in OTHER_LISTS
                            for b in getattr(prog, name)()[base[name]:]]
        self.known = np.zeros(prog.num_vars(), bool)
        self.known[_indices(prog, rhp.X)] = True
        self.known[_indices(prog, rhp.U)] = True
        if rhp.fixed_constraint is not None:
            self.known[_indices(prog, rhp.midpoints)] = True
        self._read_constraints(rhp, base)
        self._read_costs(prog)
        # Only the variables these terms use (the controls for the costs, mostly) enter the
        # products below.
        self.qcols = np.flatnonzero(np.any(self.Q != 0, axis=0) | np.any(self.Q != 0, axis=1)
                                    | (self.b != 0))
        self.acols = np.flatnonzero(np.any(self.A != 0, axis=0))
        self.A = self.A[:, self.acols]
        self.Q = self.Q[np.ix_(self.qcols, self.qcols)]
        self.b = self.b[self.qcols]

    def _read_constraints(self, rhp, base: dict[str, int]) -> None:
        prog = rhp.prog
        nz = prog.num_vars()
        u_index = _indices(prog, rhp.U)
        u_pos = np.full(nz, -1, int)
        u_pos[u_index] = np.arange(len(u_index))
        self.u_lower = np.full(len(u_index), -np.inf)
        self.u_upper = np.full(len(u_index), np.inf)
        rows, lbs, ubs = [], [], []
        x0_index = set(_indices(prog, rhp.X[0]).tolist())
        for name in ("linear_constraints", "linear_equality_constraints",
                     "bounding_box_constraints"):
            for j, b in enumerate(getattr(prog, name)()):
                # The program's own equalities tie the midpoints to their knots, which the QP's
                # parametrisation keeps exactly; X[0] is the initial state, fixed.
                idx = _indices(prog, b.variables())
                if ((name == "linear_equality_constraints" and j < base[name])
                        or set(idx.tolist()) <= x0_index):
                    continue
                if not np.all(self.known[idx]):
                    self.unsupported.append(f"{name} on variables other than X and U")
                    continue
                c = b.evaluator()
                lb, ub = c.lower_bound(), c.upper_bound()
                if name == "bounding_box_constraints" and np.all(u_pos[idx] >= 0):
                    np.maximum.at(self.u_lower, u_pos[idx], lb)
                    np.minimum.at(self.u_upper, u_pos[idx], ub)
                    continue
                keep = np.isfinite(lb) | np.isfinite(ub)
                full = np.zeros((int(keep.sum()), nz))
                np.add.at(full.T, idx, c.GetDenseA()[keep].T)
                rows.append(full)
                lbs.append(lb[keep])
                ubs.append(ub[keep])
        self.A = np.vstack(rows) if rows else np.zeros((0, nz))
        self.lb = np.concatenate(lbs) if lbs else np.zeros(0)
        self.ub = np.concatenate(ubs) if ubs else np.zeros(0)

    def _read_costs(self, prog: MathematicalProgram) -> None:
        nz = prog.num_vars()
        self.Q, self.b, self.c = np.zeros((nz, nz)), np.zeros(nz), 0.0
        for kind, bindings in (("quadratic", prog.quadratic_costs()),
                               ("linear", prog.linear_costs())):
            for b in bindings:
                idx = _indices(prog, b.variables())
                if not np.all(self.known[idx]):
                    self.unsupported.append(f"a {kind} cost on variables other than X and U")
                    continue
                e = b.evaluator()
                if kind == "quadratic":
                    np.add.at(self.Q, np.ix_(idx, idx), e.Q())
                    np.add.at(self.b, idx, e.b())
                    self.c += e.c()
                else:
                    np.add.at(self.b, idx, e.a())
                    self.c += e.b()

    def cost(self, z: np.ndarray) -> float:
        """The costs at the program's decision vector ``z``."""
        zq = z[self.qcols]
        return float(0.5 * zq @ self.Q @ zq + self.b @ zq + self.c)

    def violation(self, z: np.ndarray) -> float:
        """Total violation of the rows at the program's decision vector ``z``."""
        Az = self.A @ z[self.acols]
        return float(np.maximum(self.lb - Az, 0.0).sum() + np.maximum(Az - self.ub, 0.0).sum())


def _shift_pairs(old: tuple, new: tuple, dropped: tuple[int, ...]) -> tuple:
    """Pair arrays (copy, ...) of the previous point moved one copy down (the copies in
    ``dropped`` leave), joined with the ``new`` pairs of the copies queried now."""
    keep = old[0] != dropped[0]
    for copy in dropped[1:]:
        keep &= old[0] != copy
    return tuple(np.concatenate([o[keep] - (1 if j == 0 else 0), n])
                 for j, (o, n) in enumerate(zip(old, new, strict=True)))


class RtiSolver:
    """Gauss-Newton QP steps on a ``RecedingHorizonProgram`` (see the module docstring).

    Args:
        rhp: the receding-horizon program (its prog, X, U, system, overlap penalty, fixed
            geometry margin and initial-state constraint).
        options: RTI settings.
    """

    def __init__(self, rhp, options: RtiOptions | None = None):
        self.rhp = rhp
        self.options = options or RtiOptions()
        self.dynamics = StepDynamics(rhp.system)
        prog = rhp.prog
        L, n_u = rhp.L, rhp.n_u
        self.L, self.n_u, self.n = L, n_u, L * n_u
        self._ix = _indices(prog, rhp.X).reshape(L + 1, 3)
        self._iu = _indices(prog, rhp.U)
        self._imid = (_indices(prog, rhp.midpoints) if rhp.fixed_constraint is not None
                      else None)
        span = np.asarray(rhp.u_upper, float) - np.asarray(rhp.u_lower, float)
        self._trust = self.options.trust_fraction * np.tile(
            np.where(np.isfinite(span), span, 1.0), L)
        self._goal_weights(rhp.scene.weights)
        self.converged_step = scaled(CONVERGED_STEP, rhp.scale)
        self.fixed = None
        if rhp.fixed_constraint is not None:
            scene = rhp.scene
            fixed_scene = dc.replace(scene, obstacles=[o for o in scene.obstacles
                                                       if o.mode == "fixed"])
            world = World(fixed_scene, robot_copies=2 * L, obstacle_pairs=False)
            self.fixed = RobotPairs(fixed_scene, world, (FIXED, WALL))
            self.margin = rhp.fixed_margin
            # Pairs farther than this cannot come within the margin in one iteration.
            self.influence = self.margin + rhp.fixed_influence
        self._base = getattr(rhp, "base_bindings", None) or binding_counts(prog)
        self._counts: dict | None = None
        self.linear: _LinearParts | None = None
        self.queries = 0
        self.radius = 1.0  # trust-region scale, adapted across steps
        self._lam: np.ndarray | None = None  # the last QP's bound multipliers (warm start)
        self._last: np.ndarray | None = None  # the controls of the last plan returned
        self._end: _Point | None = None  # and its point
        self._lookup: dict[int, tuple] = {}
        # [0; I; G; Gmid] of ``_qp_data``: the first two blocks fixed, the others refilled.
        self._affine = np.zeros((1 + self.n + 6 * L, self.n))
        self._affine[1:1 + self.n] = np.eye(self.n)
        self._diagonal = np.diag_indices(self.n)

    def indices(self, variables: np.ndarray) -> np.ndarray:
        """Positions of ``variables`` in the decision vector, kept per array (the planner asks
        for X and U at every step)."""
        hit = self._lookup.get(id(variables))
        if hit is None or hit[0] is not variables:
            if len(self._lookup) >= LOOKUP_SIZE:
                self._lookup.clear()
            hit = self._lookup[id(variables)] = (variables, _indices(self.rhp.prog, variables))
        return hit[1]

    def _goal_weights(self, w) -> None:
        L = self.L
        self._Mg = np.array([w.M_g if k == L else w.M_x for k in range(1, L + 1)], float)
        m = np.maximum(self._Mg[:, 0], self._Mg[:, 1])
        self._pull = m > 0
        delta = w.huber_delta
        # With an infinite delta the program's goal pull is a quadratic cost, which the linear
        # parts hold; the pseudo-Huber form is a generic cost evaluated here.
        self._huber = math.isfinite(delta)
        self._c = np.where(self._pull, m * delta * delta if self._huber else 1.0, 1.0)
        self._c2, self._m2 = 2.0 * self._c, 2.0 * self._Mg[:, 2]
        self._pull_all = bool(np.all(self._pull))

    def _goal_terms(self, X: np.ndarray):
        """The goal pull over knots 1..L: value, gradient (L x 3), Gauss-Newton Hessian."""
        P, g, M = X[1:], self.rhp.goal, self._Mg
        e = P[:, :2] - self.rhp.target[:2]  # the goal, or the guide route's carrot
        hess = np.zeros((self.L, 3, 3))
        grad = np.zeros((self.L, 3))
        value = 0.0
        if self._huber:
            sq = M[:, 0] * e[:, 0] ** 2 + M[:, 1] * e[:, 1] ** 2
            root = np.sqrt(1.0 + sq / self._c)
            terms = self._c2 * (root - 1.0)
            hp = 1.0 / root  # h'(sq); h'' < 0 is left out (GN)
            if not self._pull_all:
                terms, hp = np.where(self._pull, terms, 0.0), np.where(self._pull, hp, 0.0)
            value += float(terms.sum())
            hm = (2.0 * hp)[:, None] * M[:, :2]  # the Hessian's diagonal in x and y
            grad[:, :2] = hm * e
            hess[:, 0, 0], hess[:, 1, 1] = hm[:, 0], hm[:, 1]
        eh = P[:, 2] - g[2]
        cos = np.cos(eh)
        value += float((self._m2 * (1.0 - cos)).sum())
        grad[:, 2] = self._m2 * np.sin(eh)
        hess[:, 2, 2] = M[:, 2] * (1.0 + cos)  # 2 J^2 of the residual 2 sqrt(M) sin(e/2)
        return value, grad, hess

    # --------------------------------------------------------------------------------------------
    def _vector(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        z = np.zeros(self._nz)
        z[self._ix.reshape(-1)] = X.reshape(-1)
        z[self._iu] = U.reshape(-1)
        if self._imid is not None:
            z[self._imid] = ((X[:-1] + X[1:]) / 2).reshape(-1)
        return z

    def _point(self, x0: np.ndarray, U: np.ndarray, previous: _Point | None = None
               ) -> _Point:
        """Roll U out from x0 and evaluate cost, violation and the residuals (the queries).

        When the rollout is ``previous``'s shifted by one sample (the first point of a warm
        step), its residuals are reused for the knots they share and only the last knot and
        step midpoint are queried."""
        L = self.L
        X = self.dynamics.rollout(x0, U)
        z = self._vector(X, U)
        goal = self._goal_terms(X)
        cost = self.linear.cost(z) + goal[0]
        violation = self.linear.violation(z)
        shifted = previous is not None and bool(
            np.max(np.abs(X[1:-1] - previous.X[2:]), initial=0.0) <= SHIFT_ATOL)
        overlap = ()
        if self.rhp.overlap is not None:
            overlap = self.rhp.overlap.residuals(X[1:], only=[L - 1] if shifted else None)
            if shifted:
                overlap = _shift_pairs(previous.overlap, overlap, (0,))
            cost += float(overlap[1] @ overlap[1])
        fixed = ()
        if self.fixed is not None:
            poses = np.vstack([X[1:], (X[:-1] + X[1:]) / 2])
            s, _, phi, n, r, _ = self.fixed.pairs(poses, self.influence,
                                                  only=[L - 1, 2 * L - 1] if shifted else None)
            fixed = (s, phi, pose_gradient(n, r))
            if shifted:
                # Copies 0..L-1 are knots 1..L, L..2L-1 the midpoints of steps 0..L-1.
                fixed = _shift_pairs(previous.fixed, fixed, (0, L))
            violation += float(np.maximum(self.margin - fixed[1], 0.0).sum())
        self.queries += 1
        return _Point(U, X, cost, violation, overlap, fixed, goal, z)

    def _qp_data(self, p: _Point):
        """The condensed QP at p: min 0.5 d'Hd + g'd, lo <= d <= hi, rlo <= R d <= rhi."""
        L, n, lin = self.L, self.n, self.linear
        A, B = self.dynamics.jacobians(p.X, p.U)
        G = self.dynamics.condense(A, B)  # dX[1:] = G dU
        _, gx, Hx = p.goal
        if len(p.overlap) and len(p.overlap[0]):
            gx, Hx = gx.copy(), Hx.copy()
            k, rho, jac = p.overlap
            np.add.at(gx, k, (2.0 * rho)[:, None] * jac)
            np.add.at(Hx, k, 2.0 * jac[:, :, None] * jac[:, None, :])
        G2 = G.reshape(3 * L, n)
        H = G2.T @ np.einsum("kij,kjm->kim", Hx, G).reshape(3 * L, n)
        g = G2.T @ gx.reshape(-1)
        # The program's linear parts through z = z(p) + T d, T the rows of [0; I; G; Gmid].
        affine = self._affine
        affine[1 + n:1 + n + 3 * L] = G2
        Gmid = affine[1 + n + 3 * L:].reshape(L, 3, n)  # 0.5 (G[k] + G[k-1]), G[-1] = 0
        if self._imid is not None:  # the program has midpoints (its fixed-geometry rows)
            np.add(G[1:], G[:-1], out=Gmid[1:])
            Gmid[0] = G[0]
            Gmid *= 0.5
        z = p.z
        zq = z[lin.qcols]
        gq = lin.Q @ zq + lin.b
        if self._q_on_u is None:
            Tq = affine[self._qrow]
            H += Tq.T @ lin.Q @ Tq
            g += Tq.T @ gq
        else:  # costs on controls only: T is a row selection (the identity for all of them)
            H += self._Qu
            g[self._q_on_u] += gq
        H[self._diagonal] += self.options.damping
        R = [affine[self._arow] if self._a_select else lin.A @ affine[self._arow]]
        Az = lin.A @ z[lin.acols]
        rlo, rhi = [lin.lb - Az], [lin.ub - Az]
        if len(p.fixed) and len(p.fixed[0]):
            s, phi, grad = p.fixed
            Gs = np.concatenate([G, Gmid])  # knots 1..L, then the midpoints 0..L-1
            R.append(np.einsum("pi,pin->pn", grad, Gs[s]))
            rlo.append(self.margin - phi)
            rhi.append(np.full(len(phi), np.inf))
        U = p.U.reshape(-1)
        lo = np.maximum(lin.u_lower - U, -self._trust * self.radius)
        hi = np.minimum(lin.u_upper - U, self._trust * self.radius)
        R, rlo, rhi = np.vstack(R), np.concatenate(rlo), np.concatenate(rhi)
        # A row that no step within the bounds can make active leaves the QP's solution as it
        # is: drop it (most workspace rows, far from the walls).
        reach = np.abs(R) @ np.maximum(-lo, hi)
        keep = (rlo > -reach) | (rhi < reach)
        return H, g, lo, hi, R[keep], rlo[keep], rhi[keep]

    def _solve_qp(self, H, g, lo, hi, R, rlo, rhi) -> tuple[np.ndarray | None, str]:
        """Solve the QP with the chosen solver: (d, "") or (None, why)."""
        name = self.options.qp_solver
        if name == "daqp":
            big = 1e30  # DAQP's infinity
            m = self.n + len(R)
            bu, bl = np.empty(m), np.empty(m)
            bu[:self.n], bu[self.n:] = hi, rhi
            bl[:self.n], bl[self.n:] = lo, rlo
            np.minimum(bu, big, out=bu)
            np.maximum(bl, -big, out=bl)
            sense = np.zeros(m, np.intc)
            sense[bu - bl <= 0.0] = 5
            H, R = np.ascontiguousarray(H), np.ascontiguousarray(R)
            warm = {}
            if self._lam is not None:
                # Warm start: the bounds active at the last QP, from their multipliers' signs.
                warm["dual_start"] = np.zeros(m)
                warm["dual_start"][:self.n] = self._lam
            d, _, flag, info = daqp.solve(H, g, R, bu, bl, sense, **warm)
            if flag < 1 and warm:
                d, _, flag, info = daqp.solve(H, g, R, bu, bl, sense)
            if flag < 1:
                self._lam = None
                return None, f"DAQP exit flag {flag}"
            self._lam = np.asarray(info["lam"][:self.n], float)
            return np.asarray(d, float), ""
        qp = MathematicalProgram()
        d = qp.NewContinuousVariables(self.n, "d")
        qp.AddQuadraticCost(H, g, d, is_convex=True)
        qp.AddBoundingBoxConstraint(lo, hi, d)
        if len(R):
            qp.AddLinearConstraint(R, rlo, rhi, d)
        solver = OsqpSolver() if name == "osqp" else ClarabelSolver()
        res = solver.Solve(qp)
        if not res.is_success():
            return None, f"{name} {res.get_solution_result().name}"
        return res.GetSolution(d), ""

    # --------------------------------------------------------------------------------------------
    def _refresh(self) -> None:
        """(Re)read the program's linear parts when bindings were added since the last step."""
        counts = binding_counts(self.rhp.prog)
        self._nz = self.rhp.prog.num_vars()
        if counts != self._counts:
            self.linear = _LinearParts(self.rhp, self._base)
            self._counts = counts
            # Each entry of z is affine in dU: its row of [0; I; G; Gmid] (the fixed initial
            # state, a control, a state X[1:], a midpoint).
            row = np.zeros(self._nz, int)
            start = 1
            for idx, size in ((self._iu, self.n), (self._ix[1:].reshape(-1), 3 * self.L),
                              (self._imid, 3 * self.L)):
                if idx is not None:
                    row[idx] = start + np.arange(len(idx))
                start += size
            self._qrow, self._arow = row[self.linear.qcols], row[self.linear.acols]
            on_u = (self._qrow >= 1) & (self._qrow <= self.n)
            self._q_on_u = self._qrow - 1 if np.all(on_u) else None
            if self._q_on_u is not None:  # the costs' Hessian over the controls, as H's
                self._Qu = np.zeros((self.n, self.n))
                self._Qu[np.ix_(self._q_on_u, self._q_on_u)] = self.linear.Q
            # Rows that are one entry of z each with coefficient 1 (the workspace bounds):
            # A T is then a selection of T's rows, exactly.
            A = self.linear.A
            self._a_select = A.shape[0] == A.shape[1] and np.array_equal(A, np.eye(len(A)))

    def _result(self, ok: bool, status: str, p: _Point, iterations: int) -> RtiResult:
        self._last = p.U.reshape(-1).copy() if ok else None
        self._end = p if ok else None
        return RtiResult(ok, status, p.z.copy(), p.merit, iterations, self.indices)

    def _iterate(self, x0: np.ndarray, p: _Point) -> tuple[_Point | None, str]:
        """One Gauss-Newton iteration from p with the trust region adapted to how well the QP
        predicted the merit's decrease: (the next point, "") or (p itself, "") when the step
        is negligible, or (None, why) when no step improves (why empty) or the QP failed."""
        H, g, lo, hi, R, rlo, rhi = self._qp_data(p)
        for _ in range(TRUST_TRIES):
            d, why = self._solve_qp(H, g, lo, hi, R, rlo, rhi)
            if d is None:
                return None, why
            if np.max(np.abs(d), initial=0.0) < self.converged_step:
                return p, ""
            trial = np.clip(p.U.reshape(-1) + d, self.linear.u_lower, self.linear.u_upper)
            q = self._point(x0, trial.reshape(self.L, self.n_u))
            predicted = -(g @ d + 0.5 * d @ H @ d)
            if q.merit <= p.merit + MERIT_RTOL * (1.0 + abs(p.merit)):
                ratio = (p.merit - q.merit) / max(predicted, 1e-12)
                if ratio > 0.75:
                    self.radius = min(1.0, 2.0 * self.radius)
                elif ratio < 0.25:
                    self.radius = max(MIN_RADIUS, 0.5 * self.radius)
                return q, ""
            self.radius = max(MIN_RADIUS, 0.25 * self.radius)
            U = p.U.reshape(-1)
            lo = np.maximum(self.linear.u_lower - U, -self._trust * self.radius)
            hi = np.minimum(self.linear.u_upper - U, self._trust * self.radius)
        return None, ""

    def solve(self, guess: np.ndarray, *, cold: bool = False) -> RtiResult:
        """One RTI step from ``guess`` (a decision vector of the program; its controls are the
        linearisation point, its states are re-rolled from the initial state).

        A guess that is not this solver's last plan shifted by one sample (the first step, a
        step after a failure, or ``cold``) is a cold start: ``cold_iterations`` iterations, and
        the program's linear parts are re-read (constraints added since are seen there)."""
        n_u = self.n_u
        U = np.asarray(guess, float)[self._iu]
        last, self._last = self._last, None
        cold = cold or last is None or not np.array_equal(
            U, np.concatenate([last[n_u:], last[-n_u:]]))
        if cold or self.linear is None:
            self._refresh()
            self._lam = None
        elif self._lam is not None:  # the controls moved one sample forward
            self._lam = np.concatenate([self._lam[n_u:], self._lam[-n_u:]])
        lin = self.linear
        if lin.unsupported:
            return RtiResult(False, "unsupported by the QP: " + "; ".join(lin.unsupported),
                             np.asarray(guess, float), math.inf, 0, self.indices)
        x0 = np.asarray(self.rhp.initial_state.evaluator().lower_bound(), float)
        U = np.clip(U, lin.u_lower, lin.u_upper)
        p = self._point(x0, U.reshape(self.L, n_u), None if cold else self._end)
        if not math.isfinite(p.merit):
            return self._result(False, "non-finite merit at the guess", p, 0)
        budget = self.options.cold_iterations if cold else self.options.iterations
        start, improved = p.merit, 0
        for it in range(budget):
            q, why = self._iterate(x0, p)
            if q is None:
                if it == 0 and why:
                    return self._result(False, f"QP failed: {why}", p, it + 1)
                break
            if q is p:
                return self._result(True, f"converged in {it + 1} iterations", p, it + 1)
            decrease = p.merit - q.merit
            p, improved = q, improved + 1
            if decrease <= self.options.min_decrease * (1.0 + abs(q.merit)):
                break  # the next QP would change little: keep its query for the next step
        if improved == 0:
            return self._result(False, f"non-improving QP step (merit {start:.6g})", p, budget)
        return self._result(True, f"improved in {improved} of {budget} iterations", p, budget)
