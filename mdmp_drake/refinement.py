"""Refinement phase: Sample-Displacement (the paper's algorithm), then an optimisation polish.

Both run on one separate Drake program: a MultibodyPlant + SceneGraph that holds the movable
obstacles on their joints, fixed geometry, the workspace walls, and the robot's executed path as
welded "ghost" copies of the robot's shapes. Which obstacles collide is one SceneGraph query
on that program's context; the candidate poses of an increment of Sample-Displacement are
checked all at once against the geometry within reach, by exact distances in the plane
(``mdmp_drake.candidate_checks``: SceneGraph's closed forms for discs, exact where it uses
GJK/EPA). During the sampling the program's world holds ``SAMPLING_RESERVE`` more than the
active set, so that the set's growth rebuilds it rarely; outside it, exactly the active set.

Ghost spacing. Ghosts sit along the piecewise-linear path so that no point of the robot moves
more than ``ghost_spacing`` between two of them. Any robot pose between two ghosts is then within
``ghost_spacing / 2`` of one of them, point by point, so an obstacle at least that far from every
ghost is clear of the whole continuous path: the refinement requires that clearance
(``ghost_margin``).

Sample-Displacement (paper section "Refinement Phase"). Each touched obstacle starts displaced by
y_i along its push direction. While some obstacle collides (with the path, another obstacle,
fixed geometry or a wall), each colliding obstacle grows y_i by Delta and tries candidate poses
at distance y_i from its original pose (translation: points on the circle, ordered by angle from
the push direction, with a seeded random phase; rotation: +-y_i; planar: turns that are multiples
of Delta rad, each with the shift of the budget |(dx, dy)| + rho_i |dtheta| = y_i it leaves, on
the circle), keeping the first collision-free one. Obstacle chains: an untouched obstacle that
a displaced one runs into stays put at first; if the pair still collides after ``chain_after``
increments of the displaced one, the untouched obstacle joins the displaced set (y = 0) and is
sampled the same way, so a push can propagate through a row of obstacles. The loop ends when
nothing collides, or when an obstacle reaches ``max_increments`` (an explicit failure that names
the obstacles left in collision).

Polish (beyond the paper). A MathematicalProgram over the free obstacles' displacements only
(``mdmp_drake.polish_program``): minimise sum_i c_i sqrt(|d_i|^2 + eps^2) (one vectorised
``DisplacementCost``) subject to a clearance for every geometry pair within reach of a free
obstacle (ghosts, obstacles, fixed, walls; bound ``ghost_margin`` from ghosts,
``OBSTACLE_MARGIN`` otherwise), all pairs of a round one ``PairClearance`` constraint: exact
planar signed distances with their gradients (``mdmp_drake.pair_clearance``), its Jacobian's
sparsity given to SNOPT. It is seeded with the sampling result; pairs that come within reach
join the next round. The caller keeps it only when the verifier passes and sum d drops.

Every hand-off is keyed by obstacle name (the overlaps in, the displacements out); indices into
``scene.obstacles`` are used only inside this module.
"""

import dataclasses as dc
import math
import time
from collections.abc import Iterable

import numpy as np
from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Capsule, Convex, Sphere
from pydrake.solvers import MathematicalProgram

from mdmp_drake.active import ACTIVE_MARGIN, ActiveSet
from mdmp_drake.candidate_checks import PlanarRows, drake_piece, shape_piece
from mdmp_drake.geometry import TRANSLATING, displacement_parts, rotation_length
from mdmp_drake.pair_clearance import PairClearance
from mdmp_drake.path import GHOST_SPACING, ObstacleOverlap, path_ghosts
from mdmp_drake.polish_program import (
    OBSTACLE_MARGIN,
    POLISH_SLACK,
    add_displacement_costs,
    magnitude,
    snopt,
    solution_status,
)
from mdmp_drake.scene import Scene, robot_scale, scaled
from mdmp_drake.wording import counted
from mdmp_drake.world import GHOST, OBSTACLE, World, convex_vertices, geometry_extent

#: Pairs closer than this (m) at the polish's starting point get a distance constraint.
POLISH_PAIR_DISTANCE = 0.3
#: Rounds of the polish: pairs that come within reach join the next round.
POLISH_ROUNDS = 3
#: Movable obstacles this close (m) to a displaced one are free in the polish too.
NEIGHBOUR_DISTANCE = 0.1
#: Most turn magnitudes (none included) a planar obstacle's candidates take per increment.
PLANAR_TURNS = 5
#: Reach (m) beyond the active set's that the sampling's world holds: the set grows a little
#: with every increment of a displacement near its edge, and each growth past what the world
#: holds rebuilds it (0.05-0.1 s at 1,000 obstacles); obstacles held beyond the set cannot be
#: conflicts (the set's invariant, ``mdmp_drake.active``), so holding them changes no check.
SAMPLING_RESERVE = 0.75

#: Displacements by obstacle name: (dx, dy) in meters for translation, (dtheta,) in radians for
#: rotation, (dx, dy, dtheta) for planar.
Displacements = dict[str, np.ndarray]
#: Displacements below this (m or rad) in a polish's output are taken as none
#: (``PolishResult.nonzero``).
POLISH_ZERO = 1e-9


@dc.dataclass
class RefinementResult:
    """Outcome of the refinement (every mapping keyed by obstacle name).

    Attributes:
        success: no collision left.
        message: what happened (names the obstacles left in collision on failure).
        displacements: obstacle name -> displacement ((dx, dy) or (dtheta,)).
        y: obstacle name -> final sampled magnitude.
        increments: total Delta increments made.
        samples: obstacle name -> candidate poses tried, rows (x, y, theta, accepted).
        chained: names of untouched obstacles that joined through a chain.
        wall_s: wall time.
    """

    success: bool
    message: str
    displacements: Displacements
    y: dict[str, float]
    increments: int
    samples: dict[str, list[list[float]]]
    chained: list[str]
    wall_s: float


@dc.dataclass
class PolishResult:
    """Outcome of the displacement polish (displacements keyed by obstacle name)."""

    success: bool
    message: str
    displacements: Displacements
    solver_status: str
    wall_s: float

    def nonzero(self) -> Displacements:
        """The displacements above ``POLISH_ZERO`` (the smooth |d| leaves values near zero on
        obstacles that need none)."""
        return {n: d for n, d in self.displacements.items() if magnitude(d) > POLISH_ZERO}


class RefinementProgram:
    """The separate Drake program of the refinement: the active set's obstacles on joints
    (``mdmp_drake.active``: those within reach of the path, grown by chains whenever a
    displacement brings a new neighbour within reach), its fixed geometry, the walls, and the
    path's ghosts welded. Obstacles outside the set are never loaded: none can become a conflict.

    Args:
        scene: the scene.
        trajectory: the executed path (N x 3).
        ghost_spacing: largest motion of a robot point between two ghosts (m); 0 (the default)
            joins the path's states by swept hulls (capsules for a centred disc robot).
    """

    def __init__(self, scene: Scene, trajectory: np.ndarray, *,
                 ghost_spacing: float = GHOST_SPACING):
        self.scene = scene
        #: The robot's scale (m) and the lengths that follow it (``mdmp_drake.scale``): the
        #: absolute constants on every bundled scene.
        self.scale = robot_scale(scene)
        self.margin = scaled(OBSTACLE_MARGIN, self.scale)
        self.slack = scaled(POLISH_SLACK, self.scale)
        self.pair_distance = scaled(POLISH_PAIR_DISTANCE, self.scale)
        self.neighbour_distance = scaled(NEIGHBOUR_DISTANCE, self.scale)
        ghosts = path_ghosts(scene, trajectory, spacing=ghost_spacing, clearance=self.margin)
        self.exact_sweep = ghosts.capsules
        self.ghosts = ghosts
        self.ghost_margin = ghosts.margin
        self.ghost_poses = ghosts.poses
        self.trajectory = np.asarray(trajectory, float)
        self.active = ActiveSet(scene, trajectory, clearance=max(ghosts.margin, self.margin))
        #: A superset of the active set with SAMPLING_RESERVE more reach, grown by the same
        #: calls, that the sampling's world holds (made when a sampling first grows the set).
        self.reserve: ActiveSet | None = None
        self.index = {o.name: i for i, o in enumerate(scene.obstacles)}
        self.d: dict[int, np.ndarray] = {}
        self._own_pieces: dict[int, list] = {}
        #: Drake programs built (the first, then one per growth of the active set past what
        #: the world holds, and one over the active set alone after a sampling that grew it).
        self.builds = 0
        #: While True (during a polish, whose constraints hold on to this world) the set does
        #: not grow; the polish's result is checked by the verifier on the whole scene.
        self.frozen = False
        #: While True (during Sample-Displacement) the world may hold more than the active set
        #: (the reserve); otherwise ``world`` holds the active set exactly, as the polishes'
        #: programs need (their plants' size is part of their numerics).
        self.sampling = False
        self._build(self.active.members)

    @property
    def world(self) -> World:
        """The program's world: the active set's obstacles on joints, the fixed geometry, the
        walls and the ghosts (during the sampling, possibly more obstacles: the reserve)."""
        if not self.sampling and self._held != self.active.members:
            self._build(self.active.members)
        return self._world

    def _build(self, members: set[int]) -> None:
        """(Re)build the program's world over ``members`` (the active set or a superset), at
        the current displacements."""
        scene, ghosts = self.scene, self.ghosts
        self._world = World(scene, robot_copies=0, obstacle_pairs=True, ghosts=ghosts.poses,
                            ghost_capsules=ghosts.capsules, ghost_hulls=ghosts.hulls,
                            obstacles=members, illustrate=False)
        self._held = set(members)
        held = [i for i in sorted(members) if scene.obstacles[i].mode != "fixed"]
        self._track_members()
        self._world.set_displacements({i: self.d[i] for i in held if i in self.d})
        self.builds += 1
        self._index_partners(held)

    def _track_members(self) -> None:
        """``movable``: the active set's movable obstacles, each with a displacement."""
        self.movable = [i for i in sorted(self.active.members)
                        if self.scene.obstacles[i].mode != "fixed"]
        for i in self.movable:
            self.d.setdefault(i, np.zeros(len(self._world.obstacle_q_indices(i))))

    def _grown(self) -> bool:
        """After the active set grew: rebuild the world unless (during the sampling) it holds
        the set already. Returns whether it was rebuilt."""
        members = self.active.members
        if self.sampling and members <= self._held:
            self._track_members()
            return False
        if not self.sampling:
            self._build(members)
            return True
        if self.reserve is None:
            self.reserve = ActiveSet(self.scene, self.trajectory, clearance=self.active.clearance,
                                     margin=ACTIVE_MARGIN + SAMPLING_RESERVE)
            self.reserve.inside |= self.active.inside  # a superset from here on
        self._build(self.reserve.members | members)
        return True

    def reach(self, i: int, distance: float) -> None:
        """Grow the active set to everything obstacle ``i`` can reach displaced by up to
        ``distance`` (its next candidates), rebuilding the program when it grows past what
        the world holds."""
        grew = self.active.grow_around(i, distance)
        if self.reserve is not None:
            self.reserve.grow_around(i, distance)
        if grew:
            self._grown()

    def reach_all(self, distances: dict[int, float]) -> None:
        """``reach`` for several obstacles (index -> distance), rebuilding the program once."""
        grown = [bool(self.active.grow_around(i, d)) for i, d in distances.items()]
        if self.reserve is not None:
            for i, d in distances.items():
                self.reserve.grow_around(i, d)
        if any(grown):
            self._grown()

    def _index_partners(self, held: list[int]) -> None:
        """Bounding circles of every geometry, so that checking one obstacle queries only the
        geometries that can reach it (pairwise queries instead of the whole scene); ``held``:
        the world's movable obstacles."""
        world, scene = self._world, self.scene
        inspector = world.query_object.inspector()
        ids, centres, radii, owners, pieces = [], [], [], [], []
        self._extent = {i: geometry_extent(scene.obstacles[i].geometry) for i in held}
        for gid, owner in world.owners.items():
            ids.append(gid)
            owners.append(owner)
            if owner.kind == OBSTACLE:
                centres.append(scene.obstacles[owner.index].pose[:2])
                radii.append(self._extent[owner.index])
                pieces.append(shape_piece(scene.obstacles[owner.index].geometry[owner.shape]))
                continue
            X = world.query_object.GetPoseInWorld(gid)
            shape = inspector.GetShape(gid)
            hull = world.hull_vertices(gid) if isinstance(shape, Convex) else None
            centres.append(X.translation()[:2].copy())
            radii.append(_shape_radius(shape, hull))
            pieces.append(drake_piece(shape, X, hull))
        self._gid = ids
        self._owner = owners
        self._centre = np.array(centres, float).reshape(-1, 2)
        self._radius = np.array(radii, float)
        self._is_obstacle = np.array([o.kind == OBSTACLE for o in owners], bool)
        self._obstacle_of = np.array([o.index if o.kind == OBSTACLE else -1 for o in owners])
        self._ids_of = {i: [g for g, o in zip(ids, owners, strict=True)
                            if o.kind == OBSTACLE and o.index == i] for i in held}
        self._rows_of = {i: np.flatnonzero(self._obstacle_of == i) for i in held}
        # Bounding-circle centres and pieces at the current displacements (kept up to date by
        # ``set``).
        self._live = self._centre.copy()
        self._planar = PlanarRows(pieces, [self.required(o.kind) for o in owners])
        for i in held:
            pose = world.obstacle_pose(i)
            self._live[self._rows_of[i]] = pose[:2]
            self._planar.move(self._rows_of[i], pose)

    # --------------------------------------------------------------------------------------------
    def name_of(self, i: int) -> str:
        return self.scene.obstacles[i].name

    def by_index(self, displacements: Displacements) -> dict[int, np.ndarray]:
        """Displacements by obstacle index (raises ValueError for an unknown name)."""
        unknown = sorted(set(displacements) - set(self.index))
        if unknown:
            raise ValueError(f"unknown obstacle(s): {', '.join(unknown)}")
        return {self.index[n]: np.asarray(d, float) for n, d in displacements.items()}

    def by_name(self, displacements: dict[int, np.ndarray]) -> Displacements:
        return {self.name_of(i): d for i, d in displacements.items()}

    def set_all(self, displacements: dict[int, np.ndarray]) -> None:
        """Every movable obstacle at its displacement in ``displacements`` (by index), or at
        its original pose."""
        for i in self.movable:
            self.set(i, displacements.get(i, np.zeros_like(self.d[i])))

    def required(self, other_kind: str) -> float:
        return self.ghost_margin if other_kind == GHOST else self.margin

    def set(self, i: int, d) -> None:
        """Displace obstacle ``i`` (a member of the active set); the set grows, and the program
        is rebuilt, when the displacement brings it within reach of an obstacle outside."""
        self.d[i] = np.atleast_1d(np.asarray(d, float)).copy()
        if not self.frozen and not self.active.covers(i, self.d[i]):
            now = {j: self.d[j] for j in self.movable}
            grew = self.active.grow(now)
            if self.reserve is not None:
                self.reserve.grow(now)
            if grew and self._grown():
                return
        world = self.world
        world.set_displacement(i, self.d[i])
        pose = world.obstacle_pose(i)
        self._live[self._rows_of[i]] = pose[:2]
        self._planar.move(self._rows_of[i], pose)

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
        centres = self._live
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

    def candidate_shortfalls(self, i: int, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle ``i`` at each of ``poses`` (K x 3, from ``candidate_poses``), the others
        where they are: (K,) how many pairs are closer than their required clearance (as in
        ``conflicts_of``, the workspace counted when the pose origin leaves it) and (K,) their
        total shortfall, every pair exact in the plane (``mdmp_drake.candidate_checks``)."""
        reach = self._extent[i] + self._radius + self.ghost_margin
        gap = np.hypot(*(self._live[None, :, :] - poses[:, None, :2]).transpose(2, 0, 1))
        near = (gap <= reach[None, :]) & (self._obstacle_of != i)[None, :]
        count, total = self._planar.shortfalls(self._pieces_of(i), poses, near)
        xmin, xmax, ymin, ymax = self.scene.workspace
        out = ~((xmin <= poses[:, 0]) & (poses[:, 0] <= xmax)
                & (ymin <= poses[:, 1]) & (poses[:, 1] <= ymax))
        return count + out, total + out * 1.0

    def _pieces_of(self, i: int) -> list:
        pieces = self._own_pieces.get(i)
        if pieces is None:
            pieces = self._own_pieces[i] = [shape_piece(s)
                                            for s in self.scene.obstacles[i].geometry]
        return pieces


def candidate_poses(ob, candidates: list[np.ndarray]) -> np.ndarray:
    """(K, 3) world poses of obstacle ``ob`` at each displacement of ``candidates`` (as
    ``displaced_pose``, to the last bit: the same sums)."""
    d = np.array(candidates, float).reshape(len(candidates), -1)
    poses = np.tile(np.asarray(ob.pose, float), (len(d), 1))
    if ob.mode in TRANSLATING:
        poses[:, :2] += d[:, :2]
    if ob.mode in ("rotate", "planar"):
        poses[:, 2] += d[:, -1]
    return poses


def _shape_radius(shape, hull: np.ndarray | None = None) -> float:
    """Radius of a Drake shape's bounding circle in its own x-y plane (``hull``: a ``Convex``
    shape's hull vertices, ``World.hull_vertices``)."""
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Capsule):
        return shape.length() / 2 + shape.radius()
    if isinstance(shape, DrakeBox):
        return math.hypot(shape.width(), shape.depth()) / 2 + 1e-9
    if isinstance(shape, Convex):
        hull = convex_vertices(shape) if hull is None else hull
        return float(max((math.hypot(*v[:2]) for v in hull), default=0.0))
    return math.inf


def _candidates(ob, y: float, direction, n: int, rng: np.random.Generator,
                delta: float = 0.0) -> list[np.ndarray]:
    """Candidate displacements of magnitude y: for translation, n points on the circle of radius
    y ordered by angle from ``direction`` (alternating sides) after a seeded random phase; for
    rotation, +-y (the preferred sign first); for planar, ``_planar_candidates``."""
    if ob.mode == "rotate":
        sign = 1.0 if (not direction or direction[0] >= 0) else -1.0
        return [np.array([sign * y]), np.array([-sign * y])]
    if ob.mode == "planar":
        return _planar_candidates(ob, y, direction, n, rng, delta)
    return [np.array(v) for v in _circle(y, direction, n, rng)]


def _circle(radius: float, direction, n: int, rng: np.random.Generator) -> list[list[float]]:
    """n points (dx, dy) on the circle of ``radius``, ordered by angle from ``direction`` (x, y)
    (alternating sides; a random start without one) after a seeded random phase."""
    base = math.atan2(direction[1], direction[0]) if direction else rng.uniform(0, 2 * math.pi)
    phase = rng.uniform(-0.5, 0.5) * (2 * math.pi / n)
    order = [0]
    for j in range(1, n // 2 + 1):
        order += [j, -j]
    order = order[:n]
    angles = [base + phase + j * 2 * math.pi / n for j in order]
    return [[radius * math.cos(a), radius * math.sin(a)] for a in angles]


def _planar_candidates(ob, y: float, direction, n: int, rng: np.random.Generator,
                       delta: float) -> list[np.ndarray]:
    """Candidates (dx, dy, dtheta) of a planar obstacle of cost magnitude |(dx, dy)| +
    rho |dtheta| = y: turns that are multiples of Delta rad (at most PLANAR_TURNS of them, evenly
    spread from none to the largest within y and half a turn; both signs, the push's first),
    each with the shift of the budget left on a circle of max(n // turns, 4) points ordered from
    the push direction. A push that prefers the turn tries the largest turns first."""
    rho = rotation_length(ob)
    step = delta if delta > 0 else y
    top = min(int(y / (rho * step) + 1e-9), int(math.pi / step)) if step > 0 else 0
    levels = sorted({round(k) for k in np.linspace(0, top, min(top + 1, PLANAR_TURNS))})
    turn_first = bool(direction) and direction[2] != 0
    sign = -1.0 if turn_first and direction[2] < 0 else 1.0
    if turn_first:
        levels.reverse()
    turns = [s * k * step for k in levels for s in ((sign, -sign) if k else (1.0,))]
    shift_dir = list(direction[:2]) if direction and not turn_first else []
    per = max(n // len(turns), 4)
    out = []
    for th in turns:
        left = max(y - rho * abs(th), 0.0)
        shifts = _circle(left, shift_dir, per, rng) if left > 0 else [[0.0, 0.0]]
        out += [np.array([dx, dy, th]) for dx, dy in shifts]
    return out


@dc.dataclass
class _Sampling:
    """State of Sample-Displacement, indexed by obstacle index (local to this module)."""

    y: dict[int, float]
    direction: dict[int, list[float]]
    active: set[int]
    increments: dict[int, int]
    blocked_by: dict[tuple[int, int], int] = dc.field(default_factory=dict)
    tried: dict[int, list[list[float]]] = dc.field(default_factory=dict)
    chained: list[int] = dc.field(default_factory=list)
    total: int = 0


def sample_displacement(program: RefinementProgram, overlaps: dict[str, ObstacleOverlap], *,
                        delta: float, samples: int, max_increments: int, seed: int,
                        chain_after: int = 10, time_limit_s: float = 120.0
                        ) -> RefinementResult:
    """The paper's refinement phase (see the module docstring); ``overlaps`` by obstacle name."""
    program.sampling = True
    try:
        return _sample(program, overlaps, delta=delta, samples=samples,
                       max_increments=max_increments, seed=seed, chain_after=chain_after,
                       time_limit_s=time_limit_s)
    finally:
        program.sampling = False


def _sample(program: RefinementProgram, overlaps: dict[str, ObstacleOverlap], *, delta: float,
            samples: int, max_increments: int, seed: int, chain_after: int,
            time_limit_s: float) -> RefinementResult:
    """``sample_displacement``'s loop, on the program in its sampling mode."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    st = _Sampling(y={}, direction={}, active=set(),
                   increments={i: 0 for i in program.movable})
    for name, ov in overlaps.items():
        i = program.index[name]
        st.y[i] = float(ov.y)
        st.direction[i] = list(ov.direction)
        program.set(i, np.asarray(st.direction[i]) * st.y[i])
    st.active = set(st.y)
    while True:
        conflicts = program.conflicts()
        if not conflicts:
            break
        progressed = False
        for i in sorted(conflicts):
            if _joins(st, i, conflicts[i], chain_after):
                progressed |= _increment(program, st, i, delta=delta, samples=samples,
                                         max_increments=max_increments, rng=rng)
        if time.perf_counter() - t0 > time_limit_s:
            progressed = False
        if not progressed:
            left = sorted(program.conflicts())
            names = ", ".join(program.scene.obstacles[i].name for i in left)
            why = ("the time limit was reached" if time.perf_counter() - t0 > time_limit_s
                   else f"refinement.max_increments={max_increments} was reached")
            return _sampling_result(program, st, False,
                                    f"{why} with obstacles still in collision: {names}",
                                    st.active, t0)
    moved = [i for i in st.active if magnitude(program.d[i]) > 0]
    return _sampling_result(program, st, True,
                            f"collision free after {counted(st.total, 'increment')} of "
                            f"Delta={delta}",
                            moved, t0)


def _joins(st: _Sampling, i: int, conflicts: list[tuple[str, int, float]],
           chain_after: int) -> bool:
    """Whether colliding obstacle ``i`` is sampled this round. An untouched obstacle hit by a
    displaced one waits for ``chain_after`` increments of the displaced partner before joining
    (y = 0); one that hits anything else joins at once. Counts the blocked pairs."""
    if i not in st.active:
        partners = [j for kind, j, _ in conflicts if kind == OBSTACLE and j in st.active]
        others = [k for k in conflicts if k[0] != OBSTACLE]
        due = any(st.blocked_by.get((j, i), 0) >= chain_after for j in partners)
        if not (due or others or not partners):
            return False
        st.active.add(i)
        st.chained.append(i)
        st.y[i] = 0.0
        st.direction[i] = []
    for kind, j, _ in conflicts:
        if kind == OBSTACLE:
            st.blocked_by[(i, j)] = st.blocked_by.get((i, j), 0) + 1
    return True


def _increment(program: RefinementProgram, st: _Sampling, i: int, *, delta: float,
               samples: int, max_increments: int, rng: np.random.Generator) -> bool:
    """Grow y_i by Delta and keep the first collision-free candidate (else the one with the
    least total shortfall). False when obstacle ``i`` is exhausted."""
    ob = program.scene.obstacles[i]
    st.increments.setdefault(i, 0)
    if st.increments[i] >= max_increments or (ob.mode == "rotate"
                                              and st.y[i] + delta > math.pi):
        return False  # exhausted: +-y beyond half a turn repeats angles already tried
    st.y[i] += delta
    st.increments[i] += 1
    st.total += 1
    program.reach(i, st.y[i])
    cands = _candidates(ob, st.y[i], st.direction[i], samples, rng, delta)
    poses = candidate_poses(ob, cands)
    count, short = program.candidate_shortfalls(i, poses)
    free = np.flatnonzero(count == 0)
    # The first collision-free candidate in order, else the first of least total shortfall;
    # the candidates up to the one kept are recorded as tried.
    best = int(free[0]) if len(free) else int(np.argmin(short))
    tried = st.tried.setdefault(i, [])
    shown = best + 1 if len(free) else len(cands)
    tried += np.column_stack([poses[:shown], count[:shown] == 0]).tolist()
    program.set(i, cands[best])
    return True


def _sampling_result(program: RefinementProgram, st: _Sampling, success: bool, message: str,
                     kept, t0: float) -> RefinementResult:
    name = program.name_of
    return RefinementResult(
        success=success, message=message,
        displacements={name(i): program.d[i].copy() for i in kept},
        y={name(i): v for i, v in st.y.items()}, increments=st.total,
        samples={name(i): rows for i, rows in st.tried.items()},
        chained=[name(i) for i in st.chained], wall_s=time.perf_counter() - t0)


def polish(program: RefinementProgram, displacements: Displacements, *,
           major_iterations: int = 200, neighbours: bool = False,
           free: Iterable[str] = (), weights: dict[str, float] | None = None) -> PolishResult:
    """Minimise sum_i c_i |d_i| subject to clearance (see the module docstring).

    The displaced obstacles are free; with ``neighbours``, so is every movable obstacle within
    ``NEIGHBOUR_DISTANCE`` of a displaced one, so that a small nudge of a neighbour can replace
    a long detour of a displaced obstacle. The obstacles named in ``free`` are free too (from
    the start given, or from their original pose). ``weights`` (obstacle name -> factor)
    multiply those obstacles' c_i in the objective (reweighted rounds).
    """
    t0 = time.perf_counter()
    start = program.by_index(displacements)
    free = sorted(set(_free_obstacles(program, start, neighbours))
                  | set(program.by_index(dict.fromkeys(free, 0.0))))
    if not free:
        return PolishResult(True, "nothing to polish", dict(displacements), "none",
                            time.perf_counter() - t0)
    program.set_all(start)
    # The polish shrinks displacements: cover the way back to each origin.
    program.reach_all({i: magnitude(start.get(i, 0.0)) + program.pair_distance
                         for i in free})
    program.frozen = True
    scene = program.scene
    program.scene = reweighted(scene, weights or {})  # the costs' c_i only; same geometry
    try:
        return _polish_free(program, displacements, start, free, major_iterations, t0)
    finally:
        program.frozen = False
        program.scene = scene


def reweighted(scene: Scene, factors: dict[str, float]) -> Scene:
    """The scene with the named obstacles' weights c_i multiplied by their factors."""
    if not factors:
        return scene
    return dc.replace(scene, obstacles=[
        dc.replace(o, weight=o.weight * factors[o.name]) if o.name in factors else o
        for o in scene.obstacles])


def _polish_free(program: RefinementProgram, displacements: Displacements,
                 start: dict[int, np.ndarray], free: list[int], major_iterations: int,
                 t0: float) -> PolishResult:
    """The polish program over ``free`` on the (frozen) program world, and its rounds: its
    variables are the free obstacles' displacements only (the other members of the active set
    stand where they are), its clearances ``PairClearance`` constraints."""
    world = program.world
    q0 = world.q.copy()

    def rounds(sweep: dict[int, float] | None) -> _Rounds:
        prog = MathematicalProgram()
        x = [prog.NewContinuousVariables(len(world.obstacle_q_indices(i)), f"d{i}")
             for i in free]
        add_displacement_costs(prog, program.scene, free, np.concatenate(x))
        world.set_q(q0)
        return _polish_rounds(program, prog, np.concatenate(x), q0, free, start,
                              major_iterations, sweep)

    r = rounds(None)
    if r.left and not r.error:
        # The first pairs were those near the start; a free obstacle's way back can cross
        # geometry farther off (a block turned flat returning upright through the path), and
        # from inside it the solve cannot recover. Once more with every pair its way back
        # can reach, kept only when it leaves no conflict.
        again = rounds({i: way_back(program.scene.obstacles[i], start.get(i, 0.0))
                        for i in free})
        if not again.left and not again.error:
            r = again
    if r.error:
        return PolishResult(False, r.error, dict(displacements), r.status,
                            time.perf_counter() - t0)
    ok = not r.left
    msg = (f"polished ({r.pairs} pair constraints)" if ok else "polish left collisions: "
           + ", ".join(program.name_of(i) for i in sorted(r.left)))
    return PolishResult(ok, msg, program.by_name(r.out), r.status, time.perf_counter() - t0)


def _free_obstacles(program: RefinementProgram, start: dict[int, np.ndarray],
                    neighbours: bool) -> list[int]:
    """The displaced obstacles, and with ``neighbours`` the movable ones near them."""
    free = {i for i, d in start.items() if magnitude(d) > 0}
    if neighbours and free:
        program.set_all(start)
        for a, b, _ in program.world.pair_distances(program.neighbour_distance):
            if a.kind == OBSTACLE and b.kind == OBSTACLE and (a.index in free) != (
                    b.index in free):
                free |= {a.index, b.index}
    return sorted(free)


@dc.dataclass
class _Rounds:
    """What the polish rounds left: displacements by index, the conflicts left, the solver
    status, the number of pair constraints, and an error message when a solve broke."""

    out: dict[int, np.ndarray]
    left: dict
    status: str
    pairs: int
    error: str = ""


def _free_q(world: World, q0: np.ndarray, free: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(indices in q of the free obstacles' displacements, in variable order; their values)."""
    idx = np.array([k for i in free for k in world.obstacle_q_indices(i)], int)
    return idx, q0[idx].copy()


def way_back(ob, d) -> float:
    """How far (m) any point of obstacle ``ob`` can travel as its displacement shrinks from
    ``d`` to zero: |t| for the translation, plus the chord 2 R sin(|dtheta| / 2) (at most 2 R)
    that a point at the circumradius R about the pivot sweeps for the rotation."""
    shift, turn = displacement_parts(ob.mode, d)
    size = float(np.linalg.norm(np.asarray(shift, float))) if shift else 0.0
    if turn:
        angle = min(abs(float(turn[0])), math.pi)
        size += 2 * geometry_extent(ob.geometry) * math.sin(angle / 2)
    return size


def _polish_rounds(program: RefinementProgram, prog: MathematicalProgram, x, q0: np.ndarray,
                   free: list[int], start: dict[int, np.ndarray], major_iterations: int,
                   sweep: dict[int, float] | None = None) -> _Rounds:
    """Up to POLISH_ROUNDS solves, each after adding, as one constraint, the pairs now within
    reach (in the first, with ``sweep``, also those a free obstacle's way back can reach:
    index -> m); the clearance is checked on the program world after each."""
    world = program.world
    pairs: set[tuple] = set()
    solver, opts = snopt(major_iterations, 1e-5)
    idx, guess = _free_q(world, q0, free)
    q = q0.copy()
    status, out, left = "none", {}, {}
    for _ in range(POLISH_ROUNDS):
        q[idx] = guess
        world.set_q(q)
        new = [(a, b, kind) for a, b, kind in _near_pairs(world, set(free), program.pair_distance,
                                                          sweep if not pairs else None)
               if (a, b) not in pairs]
        if not new and out:
            break
        if new:
            pairs |= {(a, b) for a, b, _ in new}
            world.set_q(q0)  # the non-free obstacles' configuration
            clearance = PairClearance(world, free, [(a, b) for a, b, _ in new])
            bounds = np.array([program.required(kind) + program.slack for _, _, kind in new])
            binding = prog.AddConstraint(clearance, bounds, np.full(len(new), np.inf), x)
            binding.evaluator().SetGradientSparsityPattern(clearance.sparsity())
        try:
            res = solver.Solve(prog, guess, opts)
        except RuntimeError as e:
            return _Rounds({}, {}, "error", len(pairs), f"polish solve raised: {e}")
        xs = res.GetSolution(x)
        status = solution_status(res)
        if not np.all(np.isfinite(xs)):
            return _Rounds({}, {}, status, len(pairs), "polish returned non-finite values")
        solved = dict(zip(free, np.split(xs, np.cumsum([len(world.obstacle_q_indices(i))
                                                        for i in free])[:-1]), strict=True))
        out = {i: solved[i] if i in solved else np.asarray(start[i], float)
               for i in program.movable if i in solved or i in start}
        program.set_all(out)
        left = program.conflicts()
        if not left:
            break
        guess = xs
    return _Rounds(out, left, status, len(pairs))


def _near_pairs(world: World, free: set[int], distance: float,
                sweep: dict[int, float] | None = None):
    """(geometry of a free obstacle, other geometry, other kind) for every pair closer than
    ``distance`` at the world's current configuration (other obstacles' pairs once), or with
    ``sweep`` (free obstacle index -> m) closer than ``distance`` plus the sweeps of its
    free obstacles."""
    owners = world.owners
    sweep = sweep or {}
    for r in world.query_object.ComputeSignedDistancePairwiseClosestPoints(
            distance + 2 * max(sweep.values(), default=0.0)):
        oa, ob = owners[r.id_A], owners[r.id_B]
        a_free = oa.kind == OBSTACLE and oa.index in free
        b_free = ob.kind == OBSTACLE and ob.index in free
        if sweep and r.distance >= distance + (sweep.get(oa.index, 0.0) if a_free else 0.0) + (
                sweep.get(ob.index, 0.0) if b_free else 0.0):
            continue
        if a_free:
            yield r.id_A, r.id_B, ob.kind
        elif b_free:
            yield r.id_B, r.id_A, oa.kind
