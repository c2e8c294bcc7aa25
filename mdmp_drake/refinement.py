"""Refinement phase: Sample-Displacement (the paper's algorithm), then an optimisation polish.

Both run on one separate Drake program: a MultibodyPlant + SceneGraph that holds the movable
obstacles on their joints, fixed geometry, the workspace walls, and the robot's executed path as
welded "ghost" copies of the robot's shapes. Every collision check is one SceneGraph query on
that program's context.

Ghost spacing. Ghosts sit along the piecewise-linear path so that no point of the robot moves
more than ``ghost_spacing`` between two of them. Any robot pose between two ghosts is then within
``ghost_spacing / 2`` of one of them, point by point, so an obstacle at least that far from every
ghost is clear of the whole continuous path: the refinement requires that clearance
(``ghost_margin``).

Sample-Displacement (paper section "Refinement Phase"). Each touched obstacle starts displaced by
y_i along its push direction. While some obstacle collides (with the path, another obstacle,
fixed geometry or a wall), each colliding obstacle grows y_i by Delta and tries candidate poses
at distance y_i from its original pose (translation: points on the circle, ordered by angle from
the push direction, with a seeded random phase; rotation: +-y_i), keeping the first collision-free
one. Obstacle chains: an untouched obstacle that a displaced one runs into stays put at first;
if the pair still collides after ``chain_after`` increments of the displaced one, the untouched
obstacle joins the displaced set (y = 0) and is sampled the same way, so a push can propagate
through a row of obstacles. The loop ends when nothing collides, or when an obstacle reaches
``max_increments`` (an explicit failure that names the obstacles left in collision).

Polish (beyond the paper). A MathematicalProgram over the displaced obstacles' joint positions:
minimise sum_i c_i sqrt(|d_i|^2 + eps^2) subject to MinimumDistanceLowerBoundConstraint over the
program's geometry (ghosts, obstacles, fixed, walls) with bound ``ghost_margin``, seeded with the
sampling result. The caller keeps it only when the verifier passes and sum d drops.
"""

import dataclasses as dc
import math
import time

import numpy as np
from pydrake.multibody.inverse_kinematics import DistanceConstraint
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions
from pydrake.symbolic import sqrt as sym_sqrt

from mdmp_drake.planning import ObstacleOverlap, path_samples
from mdmp_drake.scene import Scene
from mdmp_drake.world import (
    GHOST,
    OBSTACLE,
    World,
    centred_disc_radius,
    displaced_pose,
    geometry_extent,
)

#: Default ghost spacing, in meters (see the module docstring).
GHOST_SPACING = 0.004
#: Clearance kept between obstacles and from fixed geometry and walls, in meters: well above
#: the verifier's touching tolerance (1e-6 m) so that polished solutions pass it robustly.
OBSTACLE_MARGIN = 2e-4
#: Pairs closer than this (m) at the polish's starting point get a distance constraint.
POLISH_PAIR_DISTANCE = 0.3
#: Extra clearance (m) asked of the polish's constraints over the required one, well above
#: SNOPT's feasibility tolerance (1e-7), so the independent clearance check accepts the result.
POLISH_SLACK = 1e-5
#: Rounds of the polish: pairs that come within reach join the next round.
POLISH_ROUNDS = 3
#: Movable obstacles this close (m) to a displaced one are free in the polish too.
NEIGHBOUR_DISTANCE = 0.1
#: Smoothing of |d| in the polish objective (m or rad).
POLISH_EPS = 1e-3


class RefinementError(RuntimeError):
    """The refinement could not run."""


@dc.dataclass
class RefinementResult:
    """Outcome of the refinement.

    Attributes:
        success: no collision left.
        message: what happened (names the obstacles left in collision on failure).
        displacements: obstacle index -> displacement ((dx, dy) or (dtheta,)).
        y: obstacle index -> final sampled magnitude.
        increments: total Delta increments made.
        samples: obstacle index -> candidate poses tried, rows (x, y, theta, accepted).
        chained: indices of untouched obstacles that joined through a chain.
        wall_s: wall time.
    """

    success: bool
    message: str
    displacements: dict[int, np.ndarray]
    y: dict[int, float]
    increments: int
    samples: dict[int, list[list[float]]]
    chained: list[int]
    wall_s: float


@dc.dataclass
class PolishResult:
    success: bool
    message: str
    displacements: dict[int, np.ndarray]
    solver_status: str
    wall_s: float


def magnitude(d) -> float:
    """|d|: the norm of a translation or the absolute angle of a rotation."""
    return float(np.linalg.norm(np.atleast_1d(np.asarray(d, float))))


class RefinementProgram:
    """The separate Drake program of the refinement: obstacles on joints, path ghosts welded.

    Args:
        scene: the scene.
        trajectory: the executed path (N x 3).
        ghost_spacing: largest motion of a robot point between two ghosts (m).
    """

    def __init__(self, scene: Scene, trajectory: np.ndarray, *,
                 ghost_spacing: float = GHOST_SPACING):
        self.scene = scene
        extent = geometry_extent(scene.robot.geometry)
        _, ghosts = path_samples(np.asarray(trajectory, float), extent, ghost_spacing)
        self.exact_sweep = centred_disc_radius(scene.robot.geometry) is not None
        if self.exact_sweep:  # capsules between the path's states are the exact swept area
            ghosts = np.asarray(trajectory, float)
            self.ghost_margin = OBSTACLE_MARGIN
        else:
            self.ghost_margin = ghost_spacing / 2 + OBSTACLE_MARGIN
        self.ghost_poses = ghosts
        self.world = World(scene, robot_copies=0, obstacle_pairs=True, ghosts=ghosts,
                           ghost_capsules=self.exact_sweep)
        self.movable = [i for i, o in enumerate(scene.obstacles) if o.mode != "fixed"]
        self.d = {i: np.zeros(len(self.world.obstacle_q_indices(i))) for i in self.movable}
        self._index_partners()

    def _index_partners(self) -> None:
        """Bounding circles of every geometry, so that checking one obstacle queries only the
        geometries that can reach it (pairwise queries instead of the whole scene)."""
        world, scene = self.world, self.scene
        inspector = world.query_object.inspector()
        ids, centres, radii, owners = [], [], [], []
        self._extent = {i: geometry_extent(scene.obstacles[i].geometry) for i in self.movable}
        for gid, owner in world.owners.items():
            ids.append(gid)
            owners.append(owner)
            if owner.kind == OBSTACLE:
                centres.append(scene.obstacles[owner.index].pose[:2])
                radii.append(self._extent[owner.index])
                continue
            X = world.query_object.GetPoseInWorld(gid)
            shape = inspector.GetShape(gid)
            centres.append(X.translation()[:2].copy())
            radii.append(_shape_radius(shape))
        self._gid = ids
        self._owner = owners
        self._centre = np.array(centres, float).reshape(-1, 2)
        self._radius = np.array(radii, float)
        self._is_obstacle = np.array([o.kind == OBSTACLE for o in owners], bool)
        self._obstacle_of = np.array([o.index if o.kind == OBSTACLE else -1 for o in owners])
        self._ids_of = {i: [g for g, o in zip(ids, owners, strict=True)
                            if o.kind == OBSTACLE and o.index == i] for i in self.movable}

    # --------------------------------------------------------------------------------------------
    def required(self, other_kind: str) -> float:
        return self.ghost_margin if other_kind == GHOST else OBSTACLE_MARGIN

    def set(self, i: int, d) -> None:
        self.d[i] = np.atleast_1d(np.asarray(d, float)).copy()
        self.world.set_displacement(i, self.d[i])

    def conflicts(self) -> dict[int, list[tuple[str, int, float]]]:
        """Obstacle index -> [(other kind, other index, shortfall)] for every pair closer than
        its required clearance (shortfall = required - distance > 0)."""
        out: dict[int, list] = {}
        xmin, xmax, ymin, ymax = self.scene.workspace
        for a, b, dist in self.world.pair_distances(self.ghost_margin):
            if a.kind != OBSTACLE:
                continue
            need = self.required(b.kind)
            if dist < need:
                out.setdefault(a.index, []).append((b.kind, b.index, need - dist))
                if b.kind == OBSTACLE:
                    out.setdefault(b.index, []).append((OBSTACLE, a.index, need - dist))
        for i in self.movable:  # an obstacle pushed beyond the (finite) walls
            x, y, _ = self.world.obstacle_pose(i)
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                out.setdefault(i, []).append(("workspace", -1, 1.0))
        return out

    def conflicts_of(self, i: int) -> list[tuple[str, int, float]]:
        """The conflicts of obstacle ``i`` alone, by pairwise queries against the geometries
        whose bounding circles come within reach (same result as ``conflicts()[i]``)."""
        scene, world = self.scene, self.world
        centre = world.obstacle_pose(i)[:2]
        centres = self._centre.copy()
        moving = self._is_obstacle
        for j in set(self._obstacle_of[moving].tolist()):
            centres[self._obstacle_of == j] = world.obstacle_pose(j)[:2]
        reach = self._extent[i] + self._radius + self.ghost_margin
        near = np.nonzero(np.hypot(*(centres - centre).T) <= reach)[0]
        out = []
        xmin, xmax, ymin, ymax = scene.workspace
        if not (xmin <= centre[0] <= xmax and ymin <= centre[1] <= ymax):
            out.append(("workspace", -1, 1.0))
        qo = world.query_object
        own = self._ids_of[i]
        for g in near:
            owner = self._owner[g]
            if owner.kind == OBSTACLE and owner.index == i:
                continue
            need = self.required(owner.kind)
            for gid in own:
                dist = qo.ComputeSignedDistancePairClosestPoints(gid, self._gid[g]).distance
                if dist < need:
                    out.append((owner.kind, owner.index, need - dist))
        return out


def _shape_radius(shape) -> float:
    """Radius of a Drake shape's bounding circle in its own x-y plane."""
    from pydrake.geometry import Box as DrakeBox
    from pydrake.geometry import Capsule, Convex, Sphere

    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Capsule):
        return shape.length() / 2 + shape.radius()
    if isinstance(shape, DrakeBox):
        return math.hypot(shape.width(), shape.depth()) / 2 + 1e-9
    if isinstance(shape, Convex):
        hull = shape.GetConvexHull()
        return float(max((math.hypot(*hull.vertex(k)[:2]) for k in range(hull.num_vertices())),
                         default=0.0))
    return math.inf


def _candidates(ob, y: float, direction, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Candidate displacements of magnitude y: for translation, n points on the circle of radius
    y ordered by angle from ``direction`` (alternating sides) after a seeded random phase; for
    rotation, +-y (the preferred sign first)."""
    if ob.mode == "rotate":
        sign = 1.0 if (not direction or direction[0] >= 0) else -1.0
        return [np.array([sign * y]), np.array([-sign * y])]
    base = math.atan2(direction[1], direction[0]) if direction else rng.uniform(0, 2 * math.pi)
    phase = rng.uniform(-0.5, 0.5) * (2 * math.pi / n)
    order = [0]
    for j in range(1, n // 2 + 1):
        order += [j, -j]
    order = order[:n]
    angles = [base + phase + j * 2 * math.pi / n for j in order]
    return [np.array([y * math.cos(a), y * math.sin(a)]) for a in angles]


def sample_displacement(program: RefinementProgram, overlaps: dict[int, ObstacleOverlap], *,
                        delta: float, samples: int, max_increments: int, seed: int,
                        chain_after: int = 10, time_limit_s: float = 120.0
                        ) -> RefinementResult:
    """The paper's refinement phase (see the module docstring)."""
    t0 = time.perf_counter()
    scene = program.scene
    rng = np.random.default_rng(seed)
    obstacles = scene.obstacles
    y: dict[int, float] = {}
    direction: dict[int, list[float]] = {}
    for i, ov in overlaps.items():
        y[i] = float(ov.y)
        direction[i] = list(ov.direction)
        ob = obstacles[i]
        if ob.mode == "rotate":
            program.set(i, [direction[i][0] * y[i]])
        else:
            program.set(i, np.asarray(direction[i]) * y[i])
    active = set(y)
    increments = {i: 0 for i in program.movable}
    blocked_by: dict[tuple[int, int], int] = {}
    tried: dict[int, list[list[float]]] = {}
    chained: list[int] = []
    total = 0
    while True:
        conflicts = program.conflicts()
        if not conflicts:
            break
        progressed = False
        for i in sorted(conflicts):
            if i not in active:
                # An untouched obstacle hit by a displaced one: it waits for chain_after
                # increments of the displaced partner before joining.
                partners = [j for kind, j, _ in conflicts[i] if kind == OBSTACLE and j in active]
                others = [k for k in conflicts[i] if k[0] != OBSTACLE]
                due = any(blocked_by.get((j, i), 0) >= chain_after for j in partners)
                if not (due or others or not partners):
                    continue
                active.add(i)
                chained.append(i)
                y[i] = 0.0
                direction[i] = []
            for kind, j, _ in conflicts[i]:
                if kind == OBSTACLE:
                    blocked_by[(i, j)] = blocked_by.get((i, j), 0) + 1
            ob = obstacles[i]
            if increments[i] >= max_increments or (ob.mode == "rotate"
                                                   and y[i] + delta > math.pi):
                continue  # exhausted: +-y beyond half a turn repeats angles already tried
            y[i] += delta
            increments[i] += 1
            total += 1
            progressed = True
            best, best_short = None, math.inf
            for cand in _candidates(ob, y[i], direction[i], samples, rng):
                program.set(i, cand)
                left = program.conflicts_of(i)
                pose = displaced_pose(ob, cand).tolist()
                short = sum(s for _, _, s in left)
                tried.setdefault(i, []).append([*pose, 0.0 if left else 1.0])
                if not left:
                    best, best_short = cand, 0.0
                    break
                if short < best_short:
                    best, best_short = cand, short
            program.set(i, best)
        if time.perf_counter() - t0 > time_limit_s:
            progressed = False
        if not progressed:
            left = sorted(program.conflicts())
            names = ", ".join(obstacles[i].name for i in left)
            why = ("the time limit was reached" if time.perf_counter() - t0 > time_limit_s
                   else f"refinement.max_increments={max_increments} was reached")
            return RefinementResult(
                success=False, message=f"{why} with obstacles still in collision: {names}",
                displacements={i: program.d[i].copy() for i in active}, y=y,
                increments=total, samples=tried, chained=chained,
                wall_s=time.perf_counter() - t0)
    return RefinementResult(
        success=True, message=f"collision free after {total} increments of Delta={delta}",
        displacements={i: program.d[i].copy() for i in active if magnitude(program.d[i]) > 0},
        y=y, increments=total, samples=tried, chained=chained, wall_s=time.perf_counter() - t0)


def polish(program: RefinementProgram, displacements: dict[int, np.ndarray], *,
           major_iterations: int = 200, neighbours: bool = False) -> PolishResult:
    """Minimise sum_i c_i |d_i| subject to clearance (see the module docstring).

    The displaced obstacles are free; with ``neighbours``, so is every movable obstacle within
    ``NEIGHBOUR_DISTANCE`` of a displaced one, so that a small nudge of a neighbour can replace
    a long detour of a displaced obstacle.
    """
    t0 = time.perf_counter()
    scene = program.scene
    world = program.world
    free = {i for i, d in displacements.items() if magnitude(d) > 0}
    if neighbours and free:
        for i in program.movable:
            program.set(i, displacements.get(i, np.zeros_like(program.d[i])))
        for a, b, _ in world.pair_distances(NEIGHBOUR_DISTANCE):
            if a.kind == OBSTACLE and b.kind == OBSTACLE and (a.index in free) != (
                    b.index in free):
                free |= {a.index, b.index}
    free = sorted(free)
    if not free:
        return PolishResult(True, "nothing to polish", dict(displacements), "none",
                            time.perf_counter() - t0)
    for i in program.movable:
        program.set(i, displacements.get(i, np.zeros_like(program.d[i])))
    q0 = world.q.copy()
    prog = MathematicalProgram()
    q = prog.NewContinuousVariables(world.nq, "q")
    free_idx = sorted(k for i in free for k in world.obstacle_q_indices(i))
    fixed_idx = [k for k in range(world.nq) if k not in set(free_idx)]
    if fixed_idx:
        prog.AddBoundingBoxConstraint(q0[fixed_idx], q0[fixed_idx], q[fixed_idx])
    xmin, xmax, ymin, ymax = scene.workspace
    for i in free:
        ob = scene.obstacles[i]
        idx = world.obstacle_q_indices(i)
        c = float(ob.weight)
        sq = sum(q[k] * q[k] for k in idx)
        prog.AddCost(c * sym_sqrt(sq + POLISH_EPS**2))
        if ob.mode == "translate":  # keep the origin inside the workspace
            prog.AddBoundingBoxConstraint([xmin - ob.pose[0], ymin - ob.pose[1]],
                                          [xmax - ob.pose[0], ymax - ob.pose[1]], q[idx])
    # One DistanceConstraint per geometry pair that can become active: an aggregate
    # minimum-distance constraint smooths the maximum over all its pairs and, with many pairs
    # near the bound, demands more clearance than needed.
    free_set = set(free)
    pairs: set[tuple] = set()
    solver = SnoptSolver()
    opts = SolverOptions()
    opts.SetOption(solver.id(), "Major iterations limit", int(major_iterations))
    opts.SetOption(solver.id(), "Major feasibility tolerance", 1e-7)
    opts.SetOption(solver.id(), "Major optimality tolerance", 1e-5)
    guess = q0
    status, out, left = "none", {}, {}
    for _ in range(POLISH_ROUNDS):
        world.set_q(guess)
        added = 0
        for gid_a, gid_b, kind_b in _near_pairs(program, free_set, POLISH_PAIR_DISTANCE):
            if (gid_a, gid_b) in pairs:
                continue
            pairs.add((gid_a, gid_b))
            added += 1
            c = DistanceConstraint(world.plant, (gid_a, gid_b), world.plant_context,
                                   program.required(kind_b) + POLISH_SLACK, np.inf)
            prog.AddConstraint(c, q)
        if not added and out:
            break
        try:
            res = solver.Solve(prog, guess, opts)
        except RuntimeError as e:
            return PolishResult(False, f"polish solve raised: {e}", dict(displacements),
                                "error", time.perf_counter() - t0)
        qs = res.GetSolution(q)
        status = f"{res.get_solution_result().name} (info {res.get_solver_details().info})"
        if not np.all(np.isfinite(qs)):
            return PolishResult(False, "polish returned non-finite values",
                                dict(displacements), status, time.perf_counter() - t0)
        out = {}
        for i in program.movable:
            d = qs[world.obstacle_q_indices(i)]
            if i in free_set:
                out[i] = d
            elif i in displacements:
                out[i] = np.asarray(displacements[i], float)
        # Check clearance independently of the constraints; pairs that came within reach
        # join the next round.
        for i in program.movable:
            program.set(i, out.get(i, np.zeros_like(program.d[i])))
        left = program.conflicts()
        if not left:
            break
        guess = qs
    ok = not left
    msg = (f"polished ({len(pairs)} pair constraints)" if ok else
           "polish left collisions: " + ", ".join(scene.obstacles[i].name for i in sorted(left)))
    return PolishResult(ok, msg, out, status, time.perf_counter() - t0)


def _near_pairs(program: RefinementProgram, free: set[int], distance: float):
    """(geometry of a free obstacle, other geometry, other kind) for every pair closer than
    ``distance`` at the world's current configuration (other obstacles' pairs once)."""
    world = program.world
    owners = world.owners
    for r in world.query_object.ComputeSignedDistancePairwiseClosestPoints(distance):
        oa, ob = owners[r.id_A], owners[r.id_B]
        a_free = oa.kind == OBSTACLE and oa.index in free
        b_free = ob.kind == OBSTACLE and ob.index in free
        if a_free:
            yield r.id_A, r.id_B, ob.kind
        elif b_free:
            yield r.id_B, r.id_A, oa.kind
