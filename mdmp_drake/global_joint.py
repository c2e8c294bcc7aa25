"""Global joint starts: a holonomic path and every displacement near the corridor as one NLP,
solved from many random starts, whose best results seed the joint polish of the real robot.

The joint polish (``mdmp_drake.joint``) and its other seeds (``mdmp_drake.joint_starts``) are
local: seeded from the pipeline's plan or the guide's routes they settle in those plans' basins.
This stage searches more widely on a simpler problem, Definition 1 for a holonomic disc:

    min  sum_i c_i sqrt(|d_i|^2 + eps^2) + w sum_k |x_{k+1} - x_k|^2
    s.t. x_0 = start, x_K = goal (positions in the plane), |x_{k+1} - x_k| <= L,
         the disc clear of every obstacle (displaced), the fixed geometry and the walls at the
         knots and the midpoints between them, by the sagitta of the samples' chord plus
         ``MARGIN``, displaced obstacles clear of each other and of the fixed geometry by
         ``MARGIN``,
         translated obstacles inside the walls.

L is ``STEP_FRACTION`` of the robot's reach per step and K = ``SLACK`` times the straight
distance over L, so the path may bend round the clutter. The disc's radius is the robot's when
it is one centred disc, else the radius of the smallest disc holding it. The free obstacles are
the translating ones within ``CORRIDOR`` of the start-goal segment; obstacles that rotate or
move in the plane stay put here (the joint polish frees them later). Distances are the exact
planar ones of ``mdmp_drake.plane_gradients``, vectorised: one constraint per ``GROUP_STEPS``
steps' robot pairs and one for the obstacle pairs, each over its own variables with its
sparsity given to SNOPT.

Starts (``start_guess``): start 1 follows the pipeline's path from its displacements, the
next ``joint_starts.ROUTES`` the guide's routes; every other start k draws from
``numpy.random.default_rng((seed, k, 1))`` a random route of the guide's grid search
(``random_route``) or, for k a multiple of ``ROUTE_EVERY``, a lateral offset of the straight
line (from ``default_rng((seed, k))``: ``MODES`` sine modes vanishing at both ends, amplitudes
N(0, s) / j with s the k-th of ``SCALES`` in turn).
Every start but the first draws per free obstacle the path runs through a side (the one it
lies on with probability ``SAME_SIDE``) and pushes it across to that side by ``PUSH`` times
what clears it (by default none: the measured random starts ended lower from no push). A
start depends only on the scene, the plan, ``seed`` and k: the same seed gives the same
results.

The solver is SNOPT by default; ``HolonomicProgram(solver="ipopt")`` solves the same program
with IPOPT, and ``eps`` gives a schedule of the cost's smoothing (each solve from the last
one's result, a smooth cost first). Measured on clutter35 (``BENCHMARKS.md``): IPOPT lands in
the same basins as SNOPT from the same starts at about 4 times the CPU time, and the schedule
0.1, 0.01, 1e-3 m in the same ones too, so both stay options.

``global_seeds`` solves the starts in worker processes (``solve_starts``; the same results for
any number of workers) and turns the ``KEEP`` lowest results (distinct by sum d) into seeds of
``joint_starts.run_seed`` (``as_seed``): the path as the robot follows it
(``joint_starts.follow``: a robot that moves sideways, as the dct model does, follows any
such path), with the
NLP's displacements as the seed's own plan, which is verified and polished on its path beside
the joint polish (on clutter35 the joint polish fails on the best seed, and the seed's own plan
polished on its path gives the best verified plan); for a robot that cannot follow it, the path
retimed for the robot (``joint_starts.seed_path``). Every other movable obstacle near the path
is free at a tiny displacement.
"""

import concurrent.futures as cf
import dataclasses as dc
import math
import multiprocessing
import time
from collections.abc import Sequence

import numpy as np
from pydrake.solvers import IpoptSolver, MathematicalProgram, SolverOptions

from mdmp_drake.geometry import (
    displacement_cost,
    geometry_extent,
    segment_distances,
)
from mdmp_drake.guide import guide_for
from mdmp_drake.joint_starts import (
    ROUTES,
    Seed,
    count_asked,
    follow,
    guide_routes,
    resampled,
    seed_path,
    small_displacements,
)
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pair_clearance import shape_core
from mdmp_drake.plane_gradients import Distances, Pieces, signed_distances
from mdmp_drake.polish_program import (
    POLISH_EPS,
    DisplacementCost,
    autodiff_eval,
    snopt,
    solution_status,
)
from mdmp_drake.scene import FIELD_RANGES, Refinement, Scene
from mdmp_drake.starts import default_workers
from mdmp_drake.transcription import step_reach
from mdmp_drake.wording import counted
from mdmp_drake.world import centred_disc_radius

#: Largest step of the holonomic path, as a fraction of the robot's reach per step.
STEP_FRACTION = 0.9
#: Knots of the holonomic path: this times the start-goal distance over the step bound.
SLACK = 1.4
#: Translating obstacles within this distance (m) of the start-goal segment are free.
CORRIDOR = 1.0
#: Clearance (m) the NLP keeps between the disc and the obstacles and between obstacles
#: Clearance (m) the NLP keeps between obstacles, and beyond the sagitta between the disc's
#: samples (a knot and a midpoint, at most L / 2 apart: 1.3 mm for r = 0.2 m, L = 0.09 m).
MARGIN = 1e-3
#: Obstacle pairs closer than this (m) at rest get a clearance constraint.
PAIR_REACH = 0.6
#: Largest |dx|, |dy| (m) of a free obstacle.
D_MAX = 2.0
#: Weight of the path's sum of squared steps (keeps the knots evenly spaced).
PATH_WEIGHT = 1e-2
#: Sine modes of a start's lateral offset, and the amplitude scales (m) the starts cycle through
#: (0.15 / 0.4 / 0.8 m ended higher on clutter35: the wider paths cross more clutter).
MODES = 4
SCALES = (0.05, 0.1, 0.2)
#: Random starts of index k not a multiple of ``ROUTE_EVERY`` follow a random route
#: (``random_route``; on clutter35 and ias they end lower than the sine offsets): the guide's
#: grid search (``mdmp_drake.guide``) with each movable obstacle's cells dearer by
#: s * m_i * (reach_i - distance to its origin), reach_i its extent plus the robot's blocking
#: radius, s uniform in ``ROUTE_SCALE`` and m_i log-normal of spread ``ROUTE_SPREAD``: some
#: obstacles nearly free to cross, others nearly walls, so that routes commit to other gaps.
#: Best holonomic sum d over 24 such routes (seeds 0 / 1): ias 1.708 / 1.812 with (2, 16) and
#: spread 0.7, 1.601 / 1.455 with (1, 64) and 1.5, 1.490 / 1.565 with these; clutter35 (12
#: routes) 1.147 / 1.147, 1.149 / 1.149, 1.147 / 1.149 (``BENCHMARKS.md``).
ROUTE_EVERY = 4
ROUTE_SCALE = (0.5, 128.0)
ROUTE_SPREAD = 2.0
#: Probability that a start keeps an obstacle on the side of the path it lies on.
SAME_SIDE = 0.85
#: Fraction of the push that clears an obstacle from the start's path (None: uniform in [0, 1)).
#: Random starts on clutter35 (starts 1-4, ``BENCHMARKS.md``): none (0.0) ends lower than a
#: uniform push, so the random starts begin with every obstacle in place and SNOPT picks sides.
PUSH = 0.0
#: SNOPT major iterations and optimality tolerance of each start.
MAJOR_ITERATIONS = 400
OPTIMALITY_TOL = 1e-4
#: Solvers of the NLP (``HolonomicProgram(solver=...)``), and IPOPT's iteration limit and
#: tolerance.
SOLVERS = ("snopt", "ipopt")
IPOPT_ITERATIONS = 1000
IPOPT_TOL = 1e-6
#: Results turned into joint-polish seeds, and the sum d (m) below which two count as one.
KEEP = 3
DISTINCT = 1e-3
#: Displacements below this (m) in a result are taken as none.
ZERO = 1e-4
#: Largest value of ``refinement.global_starts`` (its range in ``scene.FIELD_RANGES``).
MAX_STARTS = FIELD_RANGES[Refinement]["global_starts"][1]


@dc.dataclass
class Holonomic:
    """One start's result: the path's knots (K + 1 x 2), the displacements by obstacle name,
    sum_i c_i |d_i|, whether SNOPT ended feasible, its status and the solve's wall time."""

    label: str
    path: np.ndarray
    displacements: dict[str, np.ndarray]
    sum_d: float
    feasible: bool
    status: str
    wall_s: float


def starts_asked(scene: Scene, global_starts: int | None) -> int:
    """The starts asked for, else the scene's refinement.global_starts; ValueError naming
    ``global_starts`` outside [0, MAX_STARTS] or not an integer."""
    return count_asked("global_starts", global_starts, scene.refinement.global_starts,
                       MAX_STARTS)


def robot_radius(scene: Scene) -> float:
    """The robot's disc radius (the smallest origin-centred disc holding it, if not a disc)."""
    r = centred_disc_radius(scene.robot.geometry)
    return float(r if r is not None else geometry_extent(scene.robot.geometry))


def _placed_cores(ob, pose) -> list:
    """Cores of an obstacle's shapes in the world at body pose ``pose``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    return [(v @ R.T + pose[:2], r) for v, r in (shape_core(sh) for sh in ob.geometry)]


def _box_bounds(ob, workspace) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on a translated obstacle's (dx, dy) that keep every shape inside the walls."""
    lo, hi = np.full(2, -D_MAX), np.full(2, D_MAX)
    for v, r in _placed_cores(ob, np.asarray(ob.pose, float)):
        lo = np.maximum(lo, [workspace[0] + r - v[:, 0].min(), workspace[2] + r - v[:, 1].min()])
        hi = np.minimum(hi, [workspace[1] - r - v[:, 0].max(), workspace[3] - r - v[:, 1].max()])
    return lo, np.maximum(hi, lo)


#: Pairs closer than this (m) at a round's guess are constrained in that round; after a round,
#: pairs of the result that come closer join and the NLP is solved again (``ROUNDS`` at most).
ROW_REACH = 0.3
ROUNDS = 4
#: Steps of the path whose robot pairs form one constraint (over their knots' variables).
GROUP_STEPS = 8
#: Shortfall (m) below ``MARGIN`` a result's unconstrained pairs may have and still count as
#: clear (SNOPT's feasibility tolerance is far below it).
SHORTFALL = 1e-6


def _distances(a: Pieces, b: Pieces) -> Distances:
    """``signed_distances``, also of no pairs."""
    if len(a) == 0:
        return Distances(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)))
    return signed_distances(a, b)


class _SmoothCost(DisplacementCost):
    """``DisplacementCost`` with its own smoothing: sum_i c_i sqrt(|d_i|^2 + eps^2)."""

    def __init__(self, scene: Scene, obstacles: list[int], eps: float):
        super().__init__(scene, obstacles)
        self.eps = float(eps)

    def evaluate(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        v = np.where(self.real, np.asarray(x, float)[self.columns], 0.0)
        norm = np.sqrt((v * v).sum(axis=1) + self.eps**2)
        grad = np.zeros(self.nx)
        np.add.at(grad, self.columns[self.real],
                  (self.scales[:, None] * v / norm[:, None])[self.real])
        return float(self.scales @ norm), grad


def _solver(name: str):
    """The solver and its options for one solve of the NLP (``SOLVERS``)."""
    if name == "snopt":
        return snopt(MAJOR_ITERATIONS, OPTIMALITY_TOL)
    solver, opts = IpoptSolver(), SolverOptions()
    opts.SetOption(solver.id(), "max_iter", IPOPT_ITERATIONS)
    opts.SetOption(solver.id(), "tol", IPOPT_TOL)
    opts.SetOption(solver.id(), "print_level", 0)
    return solver, opts


def _status(name: str, res) -> str:
    if name == "snopt":
        return solution_status(res)
    return f"{res.get_solution_result().name} (ipopt {res.get_solver_details().status})"


class HolonomicProgram:
    """The NLP of the module docstring for one scene and robot system: its knots, free
    obstacles and geometry pairs, with the vectorised distances and their Jacobian."""

    def __init__(self, scene: Scene, system, *, solver: str = "snopt",
                 eps: Sequence[float] = (POLISH_EPS,), reach: float | None = None):
        if solver not in SOLVERS:
            raise ValueError(f"global starts: solver must be one of {', '.join(SOLVERS)}, "
                             f"got {solver!r}")
        if not eps or any(not e > 0 for e in eps):
            raise ValueError(f"global starts: eps must be positive values, got {eps!r}")
        self.scene, self.solver, self.eps = scene, solver, tuple(float(e) for e in eps)
        self.r = robot_radius(scene)
        self.a = np.asarray(scene.start[:2], float)
        self.b = np.asarray(scene.goal[:2], float)
        self.reach = step_reach(system, scene.robot.time_step) if reach is None else reach
        self.step = STEP_FRACTION * self.reach
        if not self.step > 0:
            raise ValueError("global starts: the robot's reach per step must be positive")
        chord = self.step / 2
        self.sample_margin = self.r - math.sqrt(max(self.r**2 - chord**2 / 4, 0.0)) + MARGIN
        dist = float(np.linalg.norm(self.b - self.a))
        self.K = max(2, math.ceil(SLACK * dist / self.step))
        self._pieces(scene)
        # Samples: the interior knots, then the midpoints of every step (weights on two knots).
        k = np.arange(1, self.K)
        m = np.arange(self.K)
        self.s_knots = np.concatenate([np.c_[k, k], np.c_[m, m + 1]])
        self.s_weights = np.concatenate([np.c_[np.ones(len(k)), np.zeros(len(k))],
                                         np.full((len(m), 2), 0.5)])
        S, n = len(self.s_knots), len(self.body)
        self.robot_pairs = np.array(np.meshgrid(np.arange(S), np.arange(n), indexing="ij")
                                    ).reshape(2, -1).T
        p, q = np.triu_indices(n, 1)
        keep = (self.body[p] != self.body[q]) & ((self.body[p] >= 0) | (self.body[q] >= 0))
        p, q = p[keep], q[keep]
        swap = self.body[p] < 0  # the first of a pair is a free obstacle's piece
        self.obstacle_pairs = np.c_[np.where(swap, q, p), np.where(swap, p, q)]
        self.nz = 2 * (self.K - 1) + 2 * len(self.free)

    def _pieces(self, scene: Scene) -> None:
        """The free obstacles and the world cores of every obstacle near the corridor."""
        self.free, cores, body = [], [], []
        for i, ob in enumerate(scene.obstacles):
            placed = _placed_cores(ob, np.asarray(ob.pose, float))
            near = min(float(segment_distances(v, self.a[None], self.b[None]).min()) - r
                       for v, r in placed)
            if near > CORRIDOR + PAIR_REACH:
                continue
            mine = -1
            if ob.mode == "translate" and near <= CORRIDOR:
                mine = len(self.free)
                self.free.append(i)
            cores += placed
            body += [mine] * len(placed)
        if not cores:  # nothing near: one far-away point keeps the tables non-empty
            cores, body = [(np.array([[1e6, 1e6]]), 0.0)], [-1]
        self.table = Pieces.stack(cores)
        self.body = np.array(body, int)

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(knots (K + 1 x 2), free displacements (free x 2)) of the decision vector."""
        z = np.asarray(z, float)
        P = np.vstack([self.a, z[:2 * (self.K - 1)].reshape(-1, 2), self.b])
        return P, z[2 * (self.K - 1):].reshape(-1, 2)

    def join(self, P: np.ndarray, D: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(P, float)[1:-1].ravel(), np.asarray(D, float).ravel()])

    def _placed(self, D: np.ndarray) -> np.ndarray:
        v = self.table.vertices.copy()
        moving = self.body >= 0
        v[moving] += D[self.body[moving]][:, None, :]
        return v

    def distances(self, z: np.ndarray, robot_rows: np.ndarray, obstacle_rows: np.ndarray,
                  *, jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Signed distances of the given robot pairs (sample, piece) and obstacle pairs
        (piece, piece), and their Jacobian (rows x nz) with respect to ``z``."""
        P, D = self.split(z)
        v, t = self._placed(D), self.table
        s, p = robot_rows[:, 0], robot_rows[:, 1]
        w, kn = self.s_weights[s], self.s_knots[s]
        pos = w[:, :1] * P[kn[:, 0]] + w[:, 1:] * P[kn[:, 1]]
        disc = Pieces(pos[:, None, :], np.ones(len(s), int), np.full(len(s), self.r))
        rd = _distances(disc, Pieces(v[p], t.count[p], t.radius[p]))
        pa, pb = obstacle_rows[:, 0], obstacle_rows[:, 1]
        od = _distances(Pieces(v[pa], t.count[pa], t.radius[pa]),
                        Pieces(v[pb], t.count[pb], t.radius[pb]))
        values = np.concatenate([rd.distance, od.distance])
        if not jacobian:
            return values, None
        jac = np.zeros((len(values), self.nz))
        rows = np.arange(len(s))
        for j in range(2):  # d / d knot = -n * weight, for interior knots only
            inner = (kn[:, j] >= 1) & (kn[:, j] <= self.K - 1)
            col = 2 * (kn[inner, j] - 1)
            for c in range(2):
                np.add.at(jac, (rows[inner], col + c), -rd.normal[inner, c] * w[inner, j])
        self._add_body(jac, rows, self.body[p], rd.normal)
        orows = len(s) + np.arange(len(pa))
        self._add_body(jac, orows, self.body[pa], -od.normal)
        self._add_body(jac, orows, self.body[pb], od.normal)
        return values, jac

    def _add_body(self, jac, rows, bodies, grad) -> None:
        """Adds ``grad`` (rows x 2) to the columns of each row's free body (none for -1)."""
        ok = bodies >= 0
        col = 2 * (self.K - 1) + 2 * bodies[ok]
        for c in range(2):
            np.add.at(jac, (rows[ok], col + c), grad[ok, c])

    def sparsity(self, robot_rows: np.ndarray, obstacle_rows: np.ndarray
                 ) -> list[tuple[int, int]]:
        """(row, column) of every Jacobian entry of ``distances`` that can be non-zero."""
        out = []
        for r, (s, p) in enumerate(robot_rows):
            for k in set(self.s_knots[s]) & set(range(1, self.K)):
                out += [(r, 2 * (k - 1)), (r, 2 * (k - 1) + 1)]
            out += self._body_columns(r, self.body[p])
        for r, (pa, pb) in enumerate(obstacle_rows, start=len(robot_rows)):
            out += self._body_columns(r, self.body[pa]) + self._body_columns(r, self.body[pb])
        return out

    def _body_columns(self, row: int, body: int) -> list[tuple[int, int]]:
        if body < 0:
            return []
        col = 2 * (self.K - 1) + 2 * body
        return [(row, col), (row, col + 1)]

    def clear(self, z: np.ndarray) -> bool:
        """Whether every pair (constrained or not) keeps its clearance at ``z``."""
        values, _ = self.distances(z, self.robot_pairs, self.obstacle_pairs, jacobian=False)
        need = self.required(len(self.robot_pairs), len(self.obstacle_pairs))
        return bool((values >= need - SHORTFALL).all())

    def required(self, robot: int, obstacle: int) -> np.ndarray:
        """Lower bounds of ``robot`` robot pairs then ``obstacle`` obstacle pairs."""
        return np.concatenate([np.full(robot, self.sample_margin), np.full(obstacle, MARGIN)])

    def _near(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, _ = self.distances(z, self.robot_pairs, self.obstacle_pairs, jacobian=False)
        n = len(self.robot_pairs)
        return (self.robot_pairs[values[:n] < ROW_REACH],
                self.obstacle_pairs[values[n:] < ROW_REACH])

    def _program(self, rows: tuple[np.ndarray, np.ndarray], eps: float = POLISH_EPS):
        """The NLP with the clearance of the given pairs and the cost's smoothing ``eps``;
        (program, its variables)."""
        prog = MathematicalProgram()
        z = prog.NewContinuousVariables(self.nz, "z")
        ws = self.scene.workspace
        nk = 2 * (self.K - 1)
        prog.AddBoundingBoxConstraint(np.tile([ws[0] + self.r, ws[2] + self.r], self.K - 1),
                                      np.tile([ws[1] - self.r, ws[3] - self.r], self.K - 1),
                                      z[:nk])
        for f, i in enumerate(self.free):
            lo, hi = _box_bounds(self.scene.obstacles[i], ws)
            prog.AddBoundingBoxConstraint(lo, hi, z[nk + 2 * f:nk + 2 * f + 2])
        if self.free:
            prog.AddCost(_SmoothCost(self.scene, self.free, eps), z[nk:])
        # sum_k |x_{k+1} - x_k|^2 = |A z_knots + c|^2 with A the differences of the knots.
        A = np.zeros((2 * self.K, nk))
        c = np.zeros(2 * self.K)
        for k in range(self.K):
            for j in range(2):
                if k >= 1:
                    A[2 * k + j, 2 * (k - 1) + j] -= 1.0
                else:
                    c[j] -= self.a[j]
                if k + 1 <= self.K - 1:
                    A[2 * k + j, 2 * k + j] += 1.0
                else:
                    c[2 * k + j] += self.b[j]
        prog.AddQuadraticCost(2 * PATH_WEIGHT * A.T @ A, 2 * PATH_WEIGHT * A.T @ c, z[:nk],
                              is_convex=True)
        P = [list(self.a), *(list(z[2 * k:2 * k + 2]) for k in range(self.K - 1)),
             list(self.b)]
        for k in range(self.K):
            ex, ey = P[k + 1][0] - P[k][0], P[k + 1][1] - P[k][1]
            prog.AddConstraint(ex * ex + ey * ey <= self.step**2)
        for group in self._groups(*rows):
            self._add_clearance(prog, z, *group)
        return prog, z

    def _groups(self, robot_rows: np.ndarray, obstacle_rows: np.ndarray) -> list[tuple]:
        """The pairs split into constraints over few variables: the robot pairs by
        ``GROUP_STEPS`` steps of their samples' first knot, the obstacle pairs together."""
        empty = np.zeros((0, 2), int)
        first = self.s_knots[robot_rows[:, 0], 0] // GROUP_STEPS if len(robot_rows) else []
        out = [(robot_rows[first == g], empty) for g in np.unique(first)]
        return out + ([(empty, obstacle_rows)] if len(obstacle_rows) else [])

    def _add_clearance(self, prog, z, robot_rows: np.ndarray, obstacle_rows: np.ndarray
                       ) -> None:
        """One vectorised clearance constraint over the pairs' own variables."""
        pattern = self.sparsity(robot_rows, obstacle_rows)
        cols = np.unique([c for _, c in pattern])
        local = {c: j for j, c in enumerate(cols)}

        def evaluate(v, rows=(robot_rows, obstacle_rows), cols=cols):
            x = np.zeros(self.nz)  # the rows depend on ``cols`` only
            x[cols] = v
            values, jac = self.distances(x, *rows)
            return values, jac[:, cols]

        n = len(robot_rows) + len(obstacle_rows)
        binding = prog.AddConstraint(lambda v: autodiff_eval(evaluate, v),
                                     self.required(len(robot_rows), len(obstacle_rows)),
                                     np.full(n, np.inf), z[cols])
        binding.evaluator().SetGradientSparsityPattern([(r, local[c]) for r, c in pattern])

    def solve(self, guess: np.ndarray, label: str = "") -> Holonomic:
        """The NLP from ``guess`` (see ``_rounds``), once per value of the eps schedule, each
        from the last one's result (a smooth cost first)."""
        t = time.perf_counter()
        z = np.asarray(guess, float)
        rows = self._near(z)
        for eps in self.eps:
            z, rows, feasible, status = self._rounds(z, rows, eps)
        return self._result(label, z, feasible, status, time.perf_counter() - t)

    def _rounds(self, z: np.ndarray, rows: tuple, eps: float = POLISH_EPS) -> tuple:
        """The NLP from ``z`` in rounds (pairs that come near join; see ``ROW_REACH``);
        (z, rows, clear, the solver's status)."""
        solver, opts = _solver(self.solver)
        status, feasible = "not solved", False
        for _ in range(ROUNDS):
            prog, var = self._program(rows, eps)
            res = solver.Solve(prog, z, opts)
            zs = res.GetSolution(var)
            status = _status(self.solver, res)
            if not np.all(np.isfinite(zs)):
                break
            z = zs
            feasible = self.clear(z)
            if feasible:
                break
            near = self._near(z)
            rows = tuple(np.unique(np.vstack([a, b]), axis=0) for a, b in zip(rows, near,
                                                                               strict=True))
        return z, rows, feasible, status

    def _result(self, label, z, feasible, status, wall_s) -> Holonomic:
        P, D = self.split(z)
        d = {self.scene.obstacles[i].name: D[f].copy() for f, i in enumerate(self.free)
             if np.linalg.norm(D[f]) > ZERO}
        by_name = {o.name: o for o in self.scene.obstacles}
        total = float(sum(displacement_cost(by_name[n], v) for n, v in d.items()))
        return Holonomic(label, P, d, total, feasible, status, wall_s)

    def start_guess(self, k: int, seed: int, lines: Sequence[np.ndarray] = (),
                    displacements: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """Start k's decision vector (see the module docstring); starts below len(lines)
        follow those polylines (from the start to the goal) instead of a random path, start 0
        with ``displacements`` (by obstacle name) when given."""
        rng = np.random.default_rng((int(seed), int(k)))
        u = (self.b - self.a) / max(float(np.linalg.norm(self.b - self.a)), 1e-12)
        normal = np.array([-u[1], u[0]])
        s = np.linspace(0.0, 1.0, self.K + 1)
        amps = rng.normal(0.0, SCALES[k % len(SCALES)], MODES) / np.arange(1, MODES + 1)
        offset = sum(a * np.sin((j + 1) * math.pi * s) for j, a in enumerate(amps)) * (k > 0)
        P = self.a + s[:, None] * (self.b - self.a) + offset[:, None] * normal
        route_rng = np.random.default_rng((int(seed), int(k), 1))
        line = lines[k] if k < len(lines) else (random_route(self.scene, route_rng)
                                                   if k % ROUTE_EVERY else None)
        if line is not None:
            P = resampled(np.asarray(line, float)[:, :2], self.K + 1)
            P[0], P[-1] = self.a, self.b
        D = np.zeros((len(self.free), 2))
        for f, i in enumerate(self.free):
            ob = self.scene.obstacles[i]
            c = np.asarray(ob.pose[:2], float)
            lateral = float((c - P[np.argmin(np.linalg.norm(P - c, axis=1))]) @ normal)
            need = self.r + geometry_extent(ob.geometry) + self.sample_margin
            side = math.copysign(1.0, lateral) if lateral else 1.0
            side = side if rng.random() < SAME_SIDE else -side
            fraction = rng.random() if PUSH is None else PUSH
            if abs(lateral) < need:
                D[f] = fraction * (side * need - lateral) * normal
        if k == 0 and displacements is not None:
            names = [self.scene.obstacles[i].name for i in self.free]
            D = np.array([np.asarray(displacements.get(n, np.zeros(2)), float)[:2]
                          for n in names]).reshape(-1, 2)
        return self.join(P, D)


def random_route(scene: Scene, rng: np.random.Generator, *,
                 scale: tuple[float, float] | None = None, spread: float | None = None
                 ) -> np.ndarray | None:
    """A start-to-goal polyline (M x 2) of the guide's grid search with the movable obstacles'
    cells dearer by random weights (see ``ROUTE_SCALE``; ``scale`` and ``spread`` default to
    ``ROUTE_SCALE`` and ``ROUTE_SPREAD``); None when the guide has no route."""
    guide = guide_for(scene)
    xy = guide.cell_centres()
    s = rng.uniform(*(ROUTE_SCALE if scale is None else scale))
    spread = ROUTE_SPREAD if spread is None else spread
    weight = np.ones(len(xy))
    for ob in scene.movable():
        reach = guide.radius + geometry_extent(ob.geometry)
        depth = np.clip(reach - np.linalg.norm(xy - np.asarray(ob.pose[:2], float), axis=1),
                        0.0, None)
        weight += s * rng.lognormal(0.0, spread) * depth
    line = guide.route_on(scene.start, weight.reshape(guide.blocked.shape))
    return None if line is None else np.asarray(line.coords, float)


@dc.dataclass
class GlobalSeeds:
    """Every start's holonomic result, the joint-polish seeds made of the best ones, and the
    NLP's wall time."""

    results: list[Holonomic]
    seeds: list[Seed]
    wall_s: float

    def summary(self) -> str:
        ok = [h for h in self.results if h.feasible]
        best = min((h.sum_d for h in ok), default=math.inf)
        return (f"global starts: {len(ok)} of {counted(len(self.results), 'holonomic start')} "
                f"clear, best sum d {best:.4f}, {counted(len(self.seeds), 'seed')} "
                f"({self.wall_s:.1f} s)")


def best_results(results: list[Holonomic], keep: int = KEEP) -> list[Holonomic]:
    """The ``keep`` lowest clear results, one per sum d (within ``DISTINCT``)."""
    out: list[Holonomic] = []
    for h in sorted((h for h in results if h.feasible), key=lambda h: h.sum_d):
        if all(abs(h.sum_d - o.sum_d) > DISTINCT for o in out):
            out.append(h)
    return out[:keep]


def global_seeds(scene: Scene, system, trajectory: np.ndarray, n: int, *, seed: int,
                 displacements: dict[str, np.ndarray] | None = None,
                 workers: int | None = None) -> GlobalSeeds:
    """``n`` starts of the holonomic NLP (in ``workers`` processes, this one included; default
    one per start and CPU, ``starts.default_workers``; the results do not depend on it); the
    best ``KEEP`` results as joint-polish seeds for the real robot (``as_seed``). Start 1
    follows ``trajectory`` from its ``displacements``, the next ``ROUTES`` the guide's
    routes, the others random paths."""
    t = time.perf_counter()
    hp = HolonomicProgram(scene, system)
    lines = [np.asarray(trajectory, float)[:, :2],
             *(np.asarray(r.coords, float) for r in guide_routes(scene, ROUTES))]
    guesses = [hp.start_guess(k, seed, lines, displacements) for k in range(n)]
    results = solve_starts(hp, guesses, [f"global {k + 1}" for k in range(n)],
                           default_workers(n) if workers is None else max(1, int(workers)))
    out = [as_seed(scene, system, trajectory, h) for h in best_results(results)]
    return GlobalSeeds(results, out, time.perf_counter() - t)


def solve_starts(hp: HolonomicProgram, guesses: list[np.ndarray], labels: list[str],
                 workers: int = 1) -> list[Holonomic]:
    """``hp.solve`` from each guess, in order; with more than one worker, this process solves
    every ``workers``-th start and a pool of spawned processes the others, each on the NLP
    rebuilt from the scene's text (the same program: the same results)."""
    w = min(int(workers), len(guesses))
    if w <= 1:
        return [hp.solve(g, label) for g, label in zip(guesses, labels, strict=True)]
    job = (hp.scene.to_yaml(), hp.reach, hp.solver, hp.eps)
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=w - 1, mp_context=context) as pool:
        theirs = {k: pool.submit(_solve_start, job, guesses[k], labels[k])
                  for k in range(len(guesses)) if k % w}
        mine = {k: hp.solve(guesses[k], labels[k]) for k in range(0, len(guesses), w)}
        return [mine[k] if k in mine else theirs[k].result() for k in range(len(guesses))]


def _solve_start(job: tuple, guess: np.ndarray, label: str) -> Holonomic:
    """One start in a worker process: the NLP of ``job`` (the scene's text, the robot's reach
    per step, the solver, the eps schedule) from ``guess``."""
    text, reach, solver, eps = job
    scene = load_scene_string(text, source="<global starts scene>", warn=False)
    return HolonomicProgram(scene, None, solver=solver, eps=eps, reach=reach).solve(guess,
                                                                                   label)


def as_seed(scene: Scene, system, trajectory: np.ndarray, h: Holonomic) -> Seed:
    """A joint-polish seed of a holonomic result: its path as the robot follows it
    (``joint_starts.follow``), with the result as the seed's own plan; for a robot that
    cannot follow it, the path retimed along ``trajectory`` (``joint_starts.seed_path``).
    Every other movable obstacle near the path is free at a tiny displacement."""
    plan = {name: np.asarray(v, float) for name, v in h.displacements.items()}
    followed = follow(system, np.asarray(scene.start, float), np.asarray(scene.goal, float),
                      h.path)
    X, U = followed if followed is not None else seed_path(system, trajectory, h.path)
    d = small_displacements(scene, X)
    d.update(plan)
    return Seed(f"{h.label} (holonomic sum d {h.sum_d:.4f})", X, U, d,
                plan if followed is not None else None)
