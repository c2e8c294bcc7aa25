"""Independent feasibility check of a solution (Definition 1 of the paper).

A solution is a path x: [0, 1] -> C of the robot and a displacement d^i of every obstacle. It is
feasible when

1. x(0) = x^0 and x(1) = x^g (within the scene's goal tolerances);
2. the displaced obstacles are clear of each other, of the fixed obstacles, and lie inside the
   workspace;
3. the robot is clear of every displaced obstacle, of the fixed obstacles and of the workspace
   walls for all t in [0, 1].

This module decides "feasible" for the whole project. It reads only the scene and the Drake world
(``mdmp_drake.scene``, ``mdmp_drake.world``), never the planner's or the refinement's bookkeeping.

The path
--------
``trajectory`` is an (N x 3) array of robot states (x, y, theta), N >= 1. The continuous path is
piecewise linear in (x, y, theta) between consecutive states: segment k is
x_k + s (x_{k+1} - x_k), s in [0, 1], with theta interpolated as given (not wrapped, so a step
from 3.1 to -3.1 turns the long way round, through 0). A single state is a path that stands still.

Condition 3 along the continuous path
-------------------------------------
A point of the robot at radius r <= R from the robot origin (R = ``geometry_extent`` of the robot
geometry) moves at most m = |dp| + R |dtheta| along a segment with translation dp and rotation
dtheta. Each segment is sampled so that consecutive checks are at most ``resolution`` of such
motion apart. Between two neighbouring checks a and b with motion bound g, the signed distance of
the robot to any one obstacle is 1-Lipschitz in that motion, so if its clearances phi_a, phi_b at
the two ends satisfy phi_a + phi_b >= g, the robot stays clear of that obstacle over the whole gap
(clearances are taken per obstacle, which certifies more gaps than the overall minimum would).
Where the robot crosses the gap by a translation (a segment that does not turn, or any segment
for a robot of discs centred on its origin), an obstacle the bound leaves open is checked
exactly instead: the distance from each disc's swept capsule (its centre's segment,
``plane_distances.segment_polygon``) to the obstacle's pieces, minus the radius, and for each
robot polygon the separating-axis gap of its swept hull (``_swept_gap``), at least minus the
touching tolerance; a robot grazing a wall along its face certifies this way without
bisection. Gaps that fail both are bisected down to a motion of ``min(resolution,
DEFAULT_RESOLUTION, FEATURE_GAP f) / MIN_GAP_DIVISOR``; a gap still not certified there, with
both ends clear within the touching tolerance ``min(PENETRATION_TOL, FEATURE_TOUCH f)``,
counts as touching and is accepted: an overlap hidden inside it is at most half its motion
plus that tolerance deep, at most f / 256 + f / 1000 (and 39 um) whatever the resolution. Here
f is the scene's smallest feature (``smallest_feature``: the least half-width of any shape of
the robot or an obstacle), so no shape can pass through another inside a touching gap at any
scale: a robot 10 um across meets a 20 um wall at 15 um of depth, and every touching gap of
that scene hides less than 0.05 um. On scenes whose smallest feature is 1 cm or more (every
bundled scene) both lengths are the absolute ones, 78 um and 1 um.
``Verification.touching_gaps`` counts the gaps accepted as touching.

The work is bounded: the walk checks at most ``max_poses`` poses (MAX_POSES by default,
bisection included) and evaluates at most ``max_work`` vertex pairs (MAX_WORK: a pose costs
more the more vertices meet; the pairs are also taken in chunks of PAIR_CHUNK, which bounds
the memory). A walk that reaches a limit stops, and the gaps it left open are one
violation (kind ``uncertified``, naming the limit): an uncertified gap is never feasible.

Numbers that are not numbers
----------------------------
Scenes reach the verifier through ``mdmp_drake.scene.validate_geometry`` (a scene built in
Python included); one that fails it is a ``bad_input`` violation naming the field. Beyond that,
any distance, normal or bound that still comes out NaN counts as a collision (or as the piece
being within reach), never as "out of reach".

Which distances come from where
-------------------------------
Every distance is the signed distance in the plane. Drake computes sphere-sphere and sphere-box
pairs in closed form; every other pair (one with a polygon, or two boxes) goes through FCL's
GJK/EPA, whose positive distances are upper bounds and can be far too large: measured against
exact values, a disc 4 um from a polygon read 0.14 mm and up to 0.4 mm at 1 to 10 mm, and two
prisms 0.1 to 0.6 m apart read up to 0.3 m more (the closest points found at different heights).
An overestimated clearance would certify a gap that is not clear, so those pairs are filtered out
of the Drake queries and evaluated here exactly: convex polygons by separating axes and
vertex-edge distances, discs by point-polygon distances, with candidates chosen by bounding
circles rather than by FCL. The workspace walls are also checked as half-planes, which catches
shapes pushed beyond the finite-thickness wall boxes.

The path check (``Verifier(queries="plane")``, the default) computes every pair in the plane,
for many poses at once (``mdmp_drake.plane_distances``; disc-disc and disc-box by the same
closed forms Drake uses), and the walls as half-planes only (the wall boxes lie outside the
workspace, so their distances are never smaller). ``queries="scenegraph"`` is the reference:
one SceneGraph query per pose for the closed-form pairs and the wall boxes, the plane for the
rest, in the same walk; the two agree to rounding (``tests/test_verify.py``).
"""

import copy
import dataclasses as dc
import hashlib
import math
import pickle
from collections import OrderedDict
from collections.abc import Mapping

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.trajectories import PiecewisePolynomial

from mdmp_drake.geometry import (
    DISPLACEMENT_FORM,
    DISPLACEMENT_SIZE,
    rotation_2d,
    segment_distances,
    zero_displacement,
)
from mdmp_drake.plane_distances import (
    Polygons,
    disc_polygon,
    polygon_polygon,
    rotations,
    segment_points,
    segment_polygon,
)
from mdmp_drake.scene import (
    Box,
    Disc,
    Scene,
    SceneError,
    Shape,
    polygon_width,
    validate_geometry,
)
from mdmp_drake.wording import counted
from mdmp_drake.world import (
    FIXED,
    OBSTACLE,
    ROBOT,
    WALL,
    World,
    displaced_pose,
    geometry_extent,
    shape_vertices,
)

#: Path resolution in meters: no point of the robot moves more than this between two checks.
#: The gaps between checks are certified (see the module docstring), so this trades queries
#: against bisection, not soundness: at 5 mm a path costs about 200 queries per meter, and every
#: gap with more than 2.5 mm of clearance at both ends certifies without bisection.
DEFAULT_RESOLUTION = 0.005
#: Distances above -PENETRATION_TOL (meters) count as touching, not overlapping. The distances
#: used here are exact to rounding (a few ulps), but displacements are produced by the planner and
#: the refinement through FCL's EPA, whose penetration depths are accurate to about 1e-6 m
#: (measured up to 9e-7 m for a disc against a polygon): a displacement that those checks accept
#: as exactly touching must not fail here.
PENETRATION_TOL = 1e-6
#: Gaps are bisected down to a motion of resolution / MIN_GAP_DIVISOR before they count as
#: touching.
MIN_GAP_DIVISOR = 64
#: The touching tolerance is at most this fraction of the scene's smallest feature f (the least
#: half-width of any shape), so that it stays far below every shape's size at any scale; at
#: f >= 1 mm it is PENETRATION_TOL itself.
FEATURE_TOUCH = 1e-3
#: The bisection's smallest gap is at most this fraction of f over MIN_GAP_DIVISOR; at f >= 1 cm
#: (every bundled scene's smallest feature is 2 cm or more) it is DEFAULT_RESOLUTION's.
FEATURE_GAP = 0.5
#: Most poses one path check evaluates, bisection included (a path needing more even steps than
#: this is bad input, as one needing more than MAX_CHECKS); a walk that reaches it reports the
#: gaps it left open as ``uncertified``. A plan of the bundled scenes takes a few thousand (ias
#: 1,178). A pose costs more the more obstacles lie within reach of the path: a turning robot
#: of two discs along a rail of 200 boxes, every gap touching and bisected, stops after 131,081
#: poses and 2.4 s of CPU on the 2-core machine (``benchmarks/verify_grazing.py``).
MAX_POSES = 250_000
#: Most vertex pairs one path check ("plane") evaluates: a pose of a robot of n vertices
#: against an obstacle of m costs n x m (a disc counts as one vertex), a swept certificate
#: (n + m)^2. MAX_POSES bounds the poses, this bounds the work of each: a 1,000-vertex robot
#: turning along a rail of 196 boxes, every gap touching, ran past 300 s under MAX_POSES alone.
#: The 200-box rail walks of ``benchmarks/verify_grazing.py`` take 1.8e7 (disc, 100 passes) and
#: 7.1e7 (square, 100 passes); at about 7e6 pairs a second of CPU (2-core machine) the limit
#: bounds a check to about 15 s. A walk that reaches it reports ``uncertified``, naming it.
MAX_WORK = 100_000_000
#: Most vertex pairs one array operation of the "plane" path check holds (bounds its memory to
#: a few times PAIR_CHUNK x 8 bytes: a 1,000-vertex robot beside a 1,000-vertex obstacle took
#: 2.4 GB for one pair block before the pairs were taken in chunks).
PAIR_CHUNK = 2_000_000
#: Added (m) to every bound when pruning obstacles and path segments beyond the query distance
#: (``Verifier.within_reach``), far above the rounding of the bounding-circle arithmetic.
PRUNE_MARGIN = 1e-3
#: How the path check computes the robot's clearances: "plane" (every pair by exact distances
#: in the plane, many poses per call; the default) or "scenegraph" (one SceneGraph query per
#: pose, polygons in the plane; the reference the first is tested against).
PATH_QUERIES = ("plane", "scenegraph")
#: Poses whose clearances the "plane" path check computes in one call (bounds its memory to
#: about BATCH_POSES x (obstacles within reach) x 8 bytes per array).
BATCH_POSES = 4096
#: Verdicts a ``Verifier`` keeps, so that checking the same solution again costs nothing: enough
#: for the candidates of a solve's polishes and their other starts between a plan's first check
#: and its final one (a verdict is a few hundred bytes).
KEPT_VERDICTS = 32
#: Largest number of path samples (before bisection) verify will take; more is reported as bad
#: input (about 5 km of path at the default resolution, or a state with an absurd heading).
MAX_CHECKS = 1_000_000

# Violation kinds.
START = "start"
GOAL = "goal"
OBSTACLE_OVERLAP = "obstacle_overlap"
FIXED_OVERLAP = "fixed_overlap"
WORKSPACE = "workspace"
ROBOT_COLLISION = "robot_collision"
FIXED_MOVED = "fixed_moved"
BAD_INPUT = "bad_input"
UNCERTIFIED = "uncertified"

# Key of the workspace boundary among the robot's clearances.
_WORKSPACE_KEY = (WALL, -1)


@dc.dataclass
class Violation:
    """One way in which a solution breaks Definition 1.

    Attributes:
        condition: 1, 2 or 3 of Definition 1 (bad displacements count as 2, a bad trajectory as 3).
        kind: start, goal, obstacle_overlap, fixed_overlap, workspace, robot_collision,
            fixed_moved, bad_input or uncertified (the path check's limit reached).
        message: what is wrong, naming the obstacles and where.
        obstacles: names of the obstacles involved (empty for start, goal and the walls).
        segment: index k of the path segment [x_k, x_{k+1}] (condition 3), else None.
        fraction: position within that segment in [0, 1] (condition 3), else None.
        state: robot (x, y, theta) at the violation (conditions 1 and 3), else None.
        depth: penetration depth in meters at the deepest point of the violation; for start and
            goal the position (m) or heading (rad) error; 0 for bad input.
    """

    condition: int
    kind: str
    message: str
    obstacles: list[str] = dc.field(default_factory=list)
    segment: int | None = None
    fraction: float | None = None
    state: list[float] | None = None
    depth: float = 0.0

    def to_dict(self) -> dict:
        return dc.asdict(self)


@dc.dataclass
class Verification:
    """The outcome of ``verify``.

    Attributes:
        feasible: no violation.
        violations: what is wrong (at most ``max_violations``).
        checks: number of robot poses checked along the path (bisection included).
        min_clearance: smallest robot clearance found along the path (m); only clearances up to
            the query distance (about ``resolution``) are seen, so inf means nothing was near.
        touching_gaps: gaps between checks accepted as touching (see the module docstring).
    """

    feasible: bool
    violations: list[Violation]
    checks: int
    min_clearance: float
    touching_gaps: int = 0

    def to_dict(self) -> dict:
        """A JSON-ready dict (an infinite ``min_clearance`` becomes None)."""
        return {
            "feasible": self.feasible,
            "violations": [v.to_dict() for v in self.violations],
            "checks": self.checks,
            "min_clearance": (self.min_clearance if math.isfinite(self.min_clearance)
                              else None),
            "touching_gaps": self.touching_gaps,
        }


# ------------------------------------------------------------------------------------------------
# Exact in-plane geometry
# ------------------------------------------------------------------------------------------------

# Shape codes: Drake computes pairs of a sphere with a sphere or a box in closed form.
_SPHERE, _BOX, _POLYGON = "S", "B", "P"


def _code(shape: Shape) -> str:
    if isinstance(shape, Disc):
        return _SPHERE
    return _BOX if isinstance(shape, Box) else _POLYGON


def _drake_exact(code_a: str, code_b: str) -> bool:
    """Whether Drake computes this pair in closed form (else FCL's GJK/EPA)."""
    return _SPHERE in (code_a, code_b) and _POLYGON not in (code_a, code_b)


@dc.dataclass
class _Piece:
    """One convex shape in the plane: a disc, or a polygon with counter-clockwise vertices."""

    key: tuple[str, int]  # owner: (kind, index)
    code: str
    centre: np.ndarray  # disc centre, or centre of the bounding circle
    radius: float  # disc radius, or radius of the bounding circle
    vertices: np.ndarray | None = None  # (n, 2)
    edges: np.ndarray | None = None  # (n, 2): vertices[i + 1] - vertices[i]
    normals: np.ndarray | None = None  # (n, 2) outward unit normals of the edges
    offsets: np.ndarray | None = None  # normals[i] . vertices[i]

    @property
    def disc(self) -> bool:
        return self.vertices is None

    def placed(self, pose) -> "_Piece":
        """This piece (given in a body frame) with the body at pose (x, y, theta)."""
        rot = rotation_2d(pose[2])
        p = np.asarray(pose[:2], float)
        centre = rot @ self.centre + p
        if self.disc:
            return _Piece(self.key, self.code, centre, self.radius)
        normals = self.normals @ rot.T
        return _Piece(self.key, self.code, centre, self.radius, self.vertices @ rot.T + p,
                      self.edges @ rot.T, normals, self.offsets + normals @ p)


def _local_piece(shape: Shape, key: tuple[str, int]) -> _Piece:
    """A shape in its owner's body frame (shape offset applied)."""
    x, y, th = shape.offset
    if isinstance(shape, Disc):
        return _Piece(key, _SPHERE, np.array([x, y], float), float(shape.radius))
    v = shape_vertices(shape) @ rotation_2d(th).T + [x, y]
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    centre = v.mean(axis=0)
    radius = float(np.linalg.norm(v - centre, axis=1).max())
    return _Piece(key, _code(shape), centre, radius, v, edges, normals,
                  (normals * v).sum(axis=1))


def _points_to_boundary(points: np.ndarray, poly: _Piece) -> float:
    """Smallest distance from any of ``points`` (m x 2) to the boundary of ``poly``."""
    diff = points[:, None, :] - poly.vertices[None, :, :]
    t = np.clip((diff * poly.edges).sum(-1) / (poly.edges * poly.edges).sum(-1), 0.0, 1.0)
    rest = diff - t[..., None] * poly.edges
    return float(np.sqrt((rest * rest).sum(-1).min()))


def _signed_distance(a: _Piece, b: _Piece) -> float:
    """Exact signed distance in the plane between two convex pieces (negative: penetration)."""
    if a.disc and b.disc:
        return float(np.hypot(*(a.centre - b.centre))) - a.radius - b.radius
    if a.disc or b.disc:
        disc, poly = (a, b) if a.disc else (b, a)
        s = float((poly.normals @ disc.centre - poly.offsets).max())
        if not s > 0.0:  # centre inside: distance to the nearest edge line (NaN stays NaN)
            return s - disc.radius
        return _points_to_boundary(disc.centre[None, :], poly) - disc.radius
    # Separating axes: for convex polygons the largest gap along an edge normal is minus the
    # penetration depth when it is <= 0.
    gaps = (float(((b.vertices @ a.normals.T).min(axis=0) - a.offsets).max()),
            float(((a.vertices @ b.normals.T).min(axis=0) - b.offsets).max()))
    gap = math.nan if math.isnan(gaps[0] + gaps[1]) else max(gaps)
    if not gap > 0.0:  # NaN stays NaN
        return gap
    return min(_points_to_boundary(a.vertices, b), _points_to_boundary(b.vertices, a))


def _workspace_clearance(pieces: list[_Piece], workspace) -> float:
    """Signed distance of placed pieces to the workspace boundary (negative: outside)."""
    xmin, xmax, ymin, ymax = workspace
    best = math.inf
    for p in pieces:
        pts = p.centre[None, :] if p.disc else p.vertices
        r = p.radius if p.disc else 0.0
        best = min(best, float(min((pts[:, 0] - xmin).min(), (xmax - pts[:, 0]).min(),
                                   (pts[:, 1] - ymin).min(), (ymax - pts[:, 1]).min())) - r)
    return best


def _point_outside(x: float, y: float, workspace) -> float:
    """How far the point (x, y) lies outside the workspace (<= 0 inside)."""
    xmin, xmax, ymin, ymax = workspace
    return max(xmin - x, x - xmax, ymin - y, y - ymax)


def _exclude_inexact_pairs(world: World) -> None:
    """Filter out of the world's queries every pair Drake does not compute in closed form."""
    scene = world.scene
    codes: dict[str, list] = {_SPHERE: [], _BOX: [], _POLYGON: []}
    for gid, owner in world.owners.items():
        if owner.kind == WALL:
            codes[_BOX].append(gid)
        elif owner.kind == ROBOT:
            codes[_code(scene.robot.geometry[owner.shape])].append(gid)
        elif owner.kind in (OBSTACLE, FIXED):
            codes[_code(scene.obstacles[owner.index].geometry[owner.shape])].append(gid)
    manager = world.scene_graph.collision_filter_manager(world.sg_context)
    everything = GeometrySet([g for ids in codes.values() for g in ids])
    if codes[_POLYGON]:
        manager.Apply(CollisionFilterDeclaration().ExcludeBetween(
            GeometrySet(codes[_POLYGON]), everything))
    if len(codes[_BOX]) > 1:
        manager.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(codes[_BOX])))


# ------------------------------------------------------------------------------------------------
# Input parsing
# ------------------------------------------------------------------------------------------------


def _parse_trajectory(trajectory) -> tuple[np.ndarray | None, Violation | None]:
    def bad(why: str) -> tuple[None, Violation]:
        return None, Violation(3, BAD_INPUT, f"trajectory: {why}")

    if isinstance(trajectory, str | bytes):
        return bad("expected an (N x 3) array of states, got a string")
    try:
        traj = np.array(trajectory, dtype=float)
    except (TypeError, ValueError, OverflowError) as e:
        return bad(f"not an (N x 3) array of numbers ({e})")
    if traj.ndim != 2 or traj.shape[1] != 3 or traj.shape[0] < 1:
        return bad(f"expected an (N x 3) array of (x, y, theta) with N >= 1, got shape "
                   f"{traj.shape}")
    finite = np.isfinite(traj).all(axis=1)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        return bad(f"state {k} is not finite: {traj[k].tolist()}")
    return traj, None


def _parse_displacements(scene: Scene, displacements
                         ) -> tuple[dict[int, np.ndarray], list[Violation]]:
    out: dict[int, np.ndarray] = {}
    problems: list[Violation] = []
    if displacements is None:
        return out, problems
    if not isinstance(displacements, Mapping):
        problems.append(Violation(2, BAD_INPUT, "displacements: expected a mapping of obstacle "
                                  f"name to displacement, got {type(displacements).__name__}"))
        return out, problems
    index = {ob.name: i for i, ob in enumerate(scene.obstacles)}
    for name, value in displacements.items():
        if not isinstance(name, str) or name not in index:
            problems.append(Violation(2, BAD_INPUT,
                                      f"displacements: unknown obstacle name {name!r}",
                                      [str(name)]))
            continue
        i = index[name]
        ob = scene.obstacles[i]

        def bad(why: str, name=name) -> Violation:
            return Violation(2, BAD_INPUT, f"displacement of obstacle {name!r}: {why}", [name])

        if isinstance(value, str | bytes | bool | np.bool_):
            problems.append(bad(f"expected numbers, got {value!r}"))
            continue
        try:
            arr = np.atleast_1d(np.asarray(value, dtype=float))
        except (TypeError, ValueError, OverflowError):
            problems.append(bad(f"expected numbers, got {value!r}"))
            continue
        expected = {"fixed": (1, 2)}.get(ob.mode, (DISPLACEMENT_SIZE[ob.mode],))
        if arr.ndim != 1 or len(arr) not in expected:
            form = DISPLACEMENT_FORM[ob.mode]
            problems.append(bad(f"a {ob.mode} obstacle takes {form}, got {value!r}"))
            continue
        if not np.isfinite(arr).all():
            problems.append(bad(f"not finite: {arr.tolist()}"))
            continue
        if ob.mode == "fixed":
            if np.any(arr != 0.0):
                problems.append(Violation(
                    2, FIXED_MOVED, f"fixed obstacle {name!r} is given the displacement "
                    f"{arr.tolist()}; fixed obstacles cannot move", [name],
                    depth=float(np.abs(arr).max())))
            continue
        out[i] = arr
    return out, problems


def _scene_problems(scene: Scene) -> list[Violation]:
    """The scene checked as a scene file is (``validate_geometry``), whoever built it: a
    ``bad_input`` violation naming the field, or none. The distances below hold only for valid
    shapes (finite sizes, simple convex polygons with edges a normal can be computed from)."""
    try:
        validate_geometry(scene, source="scene")
    except SceneError as e:
        field = e.field or ""
        condition = (3 if field.startswith("robot") else 1
                     if field.startswith(("start", "goal", "planner")) else 2)
        return [Violation(condition, BAD_INPUT, str(e))]
    except (TypeError, ValueError, AttributeError, IndexError) as e:
        return [Violation(2, BAD_INPUT, f"scene: not a valid scene ({type(e).__name__}: {e})")]
    return []


def _nonfinite_pieces(scene: Scene, robot: list[_Piece], local: list[list[_Piece]]
                      ) -> list[Violation]:
    """A ``bad_input`` violation for each shape whose plane form (vertices, edge normals,
    offsets, bounding circle) is not finite: a NaN normal makes a shape invisible to the
    distances, so it is never checked at all."""
    out = []
    owners = [(3, "robot", robot)] + [(2, f"obstacle {ob.name!r}", ps)
                                      for ob, ps in zip(scene.obstacles, local, strict=True)]
    for condition, what, pieces in owners:
        for j, p in enumerate(pieces):
            parts = [p.centre, np.array([p.radius])] + ([] if p.disc else [
                p.vertices, p.normals, p.offsets])
            if not all(np.isfinite(a).all() for a in parts):
                out.append(Violation(condition, BAD_INPUT, f"{what}, shape {j}: its vertices, "
                                     "edge normals or bounding circle are not finite"))
    return out


def shape_feature(shape: Shape) -> float:
    """Least half-width (m) of a shape: a disc's radius, half a box's shorter side, half a
    polygon's least width."""
    if isinstance(shape, Disc):
        return float(shape.radius)
    if isinstance(shape, Box):
        return 0.5 * float(min(shape.size))
    return 0.5 * polygon_width(shape.vertices)


def smallest_feature(scene: Scene) -> float:
    """The scene's smallest feature f (m): the least half-width of any shape of the robot or of
    an obstacle (inf for a scene with no shapes)."""
    shapes = list(scene.robot.geometry) + [s for ob in scene.obstacles for s in ob.geometry]
    return min((shape_feature(s) for s in shapes), default=math.inf)


def scene_tolerances(scene: Scene, resolution: float) -> tuple[float, float]:
    """(touching tolerance, smallest bisected gap) in meters for a scene checked at
    ``resolution``: min(PENETRATION_TOL, FEATURE_TOUCH f) and min(resolution,
    DEFAULT_RESOLUTION, FEATURE_GAP f) / MIN_GAP_DIVISOR, f = ``smallest_feature`` (see the
    module docstring)."""
    f = smallest_feature(scene)
    return (min(PENETRATION_TOL, FEATURE_TOUCH * f),
            min(resolution, DEFAULT_RESOLUTION, FEATURE_GAP * f) / MIN_GAP_DIVISOR)


def _check_tolerance(value, default: float, what: str) -> float:
    v = default if value is None else value
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number >= 0, got {value!r}") from None
    if not v >= 0.0:
        raise ValueError(f"{what} must be a number >= 0, got {value!r}")
    return v


# ------------------------------------------------------------------------------------------------
# Conditions 1 and 2
# ------------------------------------------------------------------------------------------------


def _fmt_state(x) -> str:
    return f"(x={x[0]:.4f}, y={x[1]:.4f}, theta={x[2]:.4f})"


def _check_endpoints(scene: Scene, traj: np.ndarray, tol: float, angle_tol: float
                     ) -> list[Violation]:
    out = []
    for kind, state, target in ((START, traj[0], scene.start), (GOAL, traj[-1], scene.goal)):
        which = "first" if kind == START else "last"
        pos = math.hypot(state[0] - target[0], state[1] - target[1])
        ang = abs(math.remainder(state[2] - target[2], 2.0 * math.pi))
        if pos > tol:
            out.append(Violation(
                1, kind, f"{kind}: the {which} state {_fmt_state(state)} is {pos:.4g} m from the "
                f"scene {kind} {_fmt_state(target)} (tolerance {tol:.4g} m)",
                state=state.tolist(), depth=pos))
        if ang > angle_tol:
            out.append(Violation(
                1, kind, f"{kind}: the heading of the {which} state ({state[2]:.4f} rad) is "
                f"{ang:.4g} rad from the scene {kind}'s ({target[2]:.4f} rad; tolerance "
                f"{angle_tol:.4g} rad)", state=state.tolist(), depth=ang))
    return out


def _pair_overlaps(pieces: list[_Piece], rows: np.ndarray, once: np.ndarray, touch: float,
                   max_work: float = math.inf) -> tuple[dict, bool]:
    """Overlapping pairs of the pieces ``rows`` (movable shapes) with any other piece, by exact
    in-plane distances on the candidates whose bounding circles meet: (OBSTACLE, i, j) with
    i < j or (FIXED, movable i, fixed j) -> signed distance, for distances below -``touch``
    (a NaN distance counts as -inf). A pair of two pieces marked ``once`` is taken in one order
    only.

    The rows are taken 64 at a time in order of x, each batch against the pieces whose centres
    lie within the batch's bounding box grown by its largest radius plus the largest radius
    (the others' circles cannot meet any of the batch's).

    Returns the overlaps and whether the pairs were all evaluated: the exact distances stop
    when the vertex pairs they cost (3 n m a pair, a disc counting as one vertex) would pass
    ``max_work``."""
    centres = np.array([p.centre for p in pieces]).reshape(-1, 2)
    radii = np.array([p.radius for p in pieces])
    owner = np.array([p.key[1] for p in pieces], int)
    fixed = np.array([p.key[0] == FIXED for p in pieces], bool)
    worst: dict[tuple, float] = {}
    work = 0
    rows = rows[np.argsort(centres[rows, 0], kind="stable")] if len(rows) else rows
    for start in range(0, len(rows), 64):
        chunk = rows[start:start + 64]
        grow = radii[chunk].max() + radii.max()
        cols = np.flatnonzero(((centres >= centres[chunk].min(axis=0) - grow) &
                               (centres <= centres[chunk].max(axis=0) + grow)).all(axis=1))
        gap = (np.hypot(*(centres[chunk, None, :] - centres[None, cols, :]).transpose(2, 0, 1))
               - radii[chunk, None] - radii[None, cols])
        later = owner[None, cols] > owner[chunk, None]
        mask = (~(gap > 0.0) & (owner[None, cols] != owner[chunk, None])
                & (~once[None, cols] | ~once[chunk, None] | later))
        for r, jj in zip(*np.nonzero(mask), strict=True):
            a, j = int(chunk[r]), int(cols[jj])
            # Separating axes, then (apart) vertex-edge distances both ways round: 3 n m.
            work += 3 * _vertex_count(pieces[a]) * _vertex_count(pieces[j])
            if work > max_work:
                return worst, False
            distance = _signed_distance(pieces[a], pieces[j])
            if distance >= -touch:
                continue
            if math.isnan(distance):
                distance = -math.inf
            i, k = int(owner[a]), int(owner[j])
            key = (FIXED, i, k) if fixed[j] else (OBSTACLE, min(i, k), max(i, k))
            worst[key] = min(worst.get(key, math.inf), distance)
    return worst, True


def _outside_workspace(scene: Scene, i: int, pieces: list[_Piece], d, touch: float
                       ) -> tuple[float, tuple]:
    """(signed clearance of obstacle i's placed pieces to the workspace boundary, -inf when it
    is NaN, and its displaced origin when that lies more than ``touch`` outside, else ())."""
    ws = scene.workspace
    clearance = _workspace_clearance(pieces, ws)
    if math.isnan(clearance):
        clearance = -math.inf
    x, y, _ = displaced_pose(scene.obstacles[i], d)
    outside = _point_outside(x, y, ws)
    if outside > touch:
        return min(clearance, -outside), (x, y)
    return clearance, ()


def _obstacle_violations(scene: Scene, worst: dict, origins: dict) -> list[Violation]:
    obstacles = scene.obstacles
    out = []
    for key, distance in sorted(worst.items(), key=lambda kv: kv[0][1:]):
        depth = -distance
        if not math.isfinite(depth):
            names = [obstacles[k].name for k in key[1:]]
            what = "its distance to the workspace boundary" if key[0] == WORKSPACE else \
                "the distance between them"
            out.append(Violation(2, {WORKSPACE: WORKSPACE, FIXED: FIXED_OVERLAP}.get(
                key[0], OBSTACLE_OVERLAP), f"obstacle{'s' if len(names) > 1 else ''} "
                f"{' and '.join(repr(n) for n in names)}: {what} is not a number; counted as "
                "an overlap", names, depth=math.inf))
            continue
        if key[0] == WORKSPACE:
            ob = obstacles[key[1]]
            msg = (f"displaced obstacle {ob.name!r} lies up to {depth:.4g} m outside the "
                   f"workspace {list(scene.workspace)}")
            if origins.get(key[1]):
                x, y = origins[key[1]]
                msg += f"; its origin is displaced to ({x:.4f}, {y:.4f})"
            out.append(Violation(2, WORKSPACE, msg, [ob.name], depth=depth))
        elif key[0] == FIXED:
            a, b = obstacles[key[1]].name, obstacles[key[2]].name
            out.append(Violation(2, FIXED_OVERLAP, f"displaced obstacle {a!r} overlaps fixed "
                                 f"obstacle {b!r} by {depth:.4g} m", [a, b], depth=depth))
        else:
            a, b = obstacles[key[1]].name, obstacles[key[2]].name
            out.append(Violation(2, OBSTACLE_OVERLAP, f"displaced obstacles {a!r} and {b!r} "
                                 f"overlap by {depth:.4g} m", [a, b], depth=depth))
    return out


# ------------------------------------------------------------------------------------------------
# Condition 3
# ------------------------------------------------------------------------------------------------


class _StopWalk(Exception):
    """Enough violations were found."""


class _WorkLimit(Exception):
    """The path check's limit of vertex pairs (MAX_WORK) is reached."""


@dc.dataclass
class _Sample:
    segment: int
    fraction: float
    pose: np.ndarray
    clear: dict  # key -> clearance (m), only those within the query distance


class _PathChecker:
    """Robot clearances along the path, gap certification and the merging of violations."""

    def __init__(self, scene: Scene, world: World, robot: list[_Piece], pieces: list[_Piece],
                 resolution: float, max_violations: int, tolerances: tuple[float, float],
                 max_poses: int):
        self.scene = scene
        self.resolution = resolution
        # Query distance: every gap's motion bound is <= resolution (a hair above for rounding).
        self.reach = resolution * (1.0 + 1e-9)
        # Whatever the resolution (a coarse resolution must not widen the gaps that count as
        # touching: a 2 cm pin fits in one at resolution 5 m), and relative to the scene's
        # smallest feature (``scene_tolerances``).
        self.touch, self.min_gap = tolerances
        self.max_poses = max_poses
        self.limit = f"{max_poses} poses"  # the limit named when the walk stops at one
        self.open_gaps = 0  # gaps left uncertified when the limit stopped the walk
        self.stopped_at: tuple[int, float] | None = None
        self.max_violations = max_violations
        self.world = world
        self.robot_pieces = robot  # the robot's shapes in its body frame (``Verifier._robot``)
        self.sweeper = _Clearances(scene, self.robot_pieces, pieces, self.reach, self.touch)
        # For each robot shape: the obstacle shapes Drake leaves to FCL, evaluated in the plane.
        self.candidates = []
        for rp in self.robot_pieces:
            mine = [p for p in pieces if not _drake_exact(rp.code, p.code)]
            if mine:
                self.candidates.append((rp, mine, np.array([p.centre for p in mine]),
                                        np.array([p.radius for p in mine])))
        self.path: PiecewisePolynomial | None = None
        self.checks = 0
        self.touching = 0
        self.min_clearance = math.inf
        self.open: dict[tuple, dict] = {}
        self.runs: list[dict] = []
        self.emitted = 0

    # --------------------------------------------------------------------------------------------
    def clearances(self, pose: np.ndarray) -> dict:
        """Clearance of the robot at ``pose`` to each owner within the query distance."""
        self.checks += 1
        reach = self.reach
        out: dict[tuple, float] = {}
        self.world.set_robot_pose(pose)
        for c in self.world.signed_distances(reach):
            if c.a.kind != ROBOT:
                continue
            key = _WORKSPACE_KEY if c.b.kind == WALL else (c.b.kind, c.b.index)
            d = -math.inf if math.isnan(c.distance) else c.distance
            out[key] = min(out.get(key, math.inf), d)
        for rp, pieces, centres, radii in self.candidates:
            placed = rp.placed(pose)
            gap = np.hypot(*(centres - placed.centre).T) - radii - placed.radius
            for k in np.flatnonzero(~(gap > reach)):
                d = _signed_distance(placed, pieces[k])
                key = pieces[k].key
                out[key] = -math.inf if math.isnan(d) else min(out.get(key, math.inf), d)
        ws = self.scene.workspace
        wall = _workspace_clearance([p.placed(pose) for p in self.robot_pieces], ws)
        outside = _point_outside(pose[0], pose[1], ws)
        if outside > self.touch:
            wall = min(wall, -outside)
        out[_WORKSPACE_KEY] = min(out.get(_WORKSPACE_KEY, math.inf), wall)
        out = {k: -math.inf if math.isnan(v) else v for k, v in out.items()
               if not v > reach}  # NaN: a collision, never beyond reach
        if out:
            self.min_clearance = min(self.min_clearance, min(out.values()))
        return out

    def sample(self, traj: np.ndarray, k: int, f: float) -> _Sample:
        if len(traj) == 1:
            pose = traj[0]
        elif f >= 1.0:
            pose = traj[k + 1]
        elif f <= 0.0:
            pose = traj[k]
        else:
            if self.path is None:
                self.path = PiecewisePolynomial.FirstOrderHold(np.arange(len(traj), dtype=float),
                                                               traj.T)
            pose = self.path.value(k + f)[:, 0]
        return _Sample(k, f, pose, self.clearances(pose))

    # --------------------------------------------------------------------------------------------
    def certify(self, traj, k: int, a: _Sample, b: _Sample, fa: float, fb: float, g: float
                ) -> None:
        """Certify the gap between samples a and b (fractions fa, fb of segment k, motion g)."""
        tol = self.touch
        reach = self.reach
        open_ = []
        for key in a.clear.keys() | b.clear.keys():
            ca, cb = a.clear.get(key, reach), b.clear.get(key, reach)
            if ca < -tol or cb < -tol:
                continue  # a violation at an end; reported there
            if ca + cb + 2.0 * tol < g:
                open_.append(key)
        if not open_ or self._swept(traj, k, a, b, open_):
            return
        if g <= self.min_gap:
            self.touching += 1
            return
        if self.checks >= self.max_poses:
            self.open_gaps += 1
            self.stopped_at = self.stopped_at or (k, fa)
            raise _StopWalk
        fm = 0.5 * (fa + fb)
        m = self.sample(traj, k, fm)
        self.certify(traj, k, a, m, fa, fm, 0.5 * g)
        self.emit(m)
        self.certify(traj, k, m, b, fm, fb, 0.5 * g)

    def _swept(self, traj, k: int, a: _Sample, b: _Sample, keys: list) -> bool:
        """The batched walk's exact swept certificate (``_Clearances.swept_clear``) for the
        owners ``keys`` over the gap from a to b on segment k."""
        sweeper = self.sweeper
        if not sweeper.straight(traj, np.array([k]))[0]:
            return False
        col = sweeper.col
        if any(key not in col for key in keys):  # an owner it holds no pieces of: bisect
            return False
        cols = np.array([col[key] for key in keys], int)
        return bool(sweeper.swept_clear(a.pose[None, :], b.pose[None, :],
                                        np.zeros(len(cols), int), cols).all())

    def emit(self, s: _Sample) -> None:
        """Take the next sample in path order; merge runs of violations per owner."""
        self.emitted += 1
        bad = {k: -v for k, v in s.clear.items() if v < -self.touch}
        for key in [k for k in self.open if k not in bad]:
            self.runs.append(self.open.pop(key))
        for key, depth in bad.items():
            run = self.open.get(key)
            if run is None:
                if len(self.runs) + len(self.open) >= self.max_violations:
                    raise _StopWalk
                self.open[key] = {"key": key, "depth": depth, "deepest": s, "first": s,
                                  "last": s, "order": self.emitted}
            else:
                run["last"] = s
                if depth > run["depth"]:
                    run["depth"], run["deepest"] = depth, s

    def walk(self, traj: np.ndarray, motions: np.ndarray, counts: np.ndarray,
             far: np.ndarray) -> None:
        """Check the path in order. A segment marked ``far`` has nothing within the query
        distance anywhere along it (``Verifier.within_reach`` proves it from bounding circles):
        its end is checked, and sampled densely only if the check contradicts that."""
        try:
            prev = self.sample(traj, 0, 0.0)
            self.emit(prev)
            for k in range(len(traj) - 1):
                if far[k]:
                    cur = self.sample(traj, k, 1.0)
                    if not (prev.clear or cur.clear):
                        prev = self._knot(traj, k, cur)
                        continue
                n = int(counts[k])
                g = float(motions[k]) / n
                for j in range(1, n + 1):
                    f = 1.0 if j == n else j / n
                    cur = self.sample(traj, k, f)
                    self.certify(traj, k, prev, cur, (j - 1) / n, f, g)
                    prev = self._knot(traj, k, cur) if j == n else self._next(cur)
        except _StopWalk:
            pass
        self.runs += self.open.values()
        self.open = {}

    def _knot(self, traj: np.ndarray, k: int, cur: _Sample) -> _Sample:
        if k + 1 < len(traj) - 1:
            cur.segment, cur.fraction = k + 1, 0.0  # knot x_{k+1} starts segment k+1
        return self._next(cur)

    def _next(self, cur: _Sample) -> _Sample:
        self.emit(cur)
        return cur

    def violations(self) -> list[Violation]:
        return _run_violations(self.scene, self.runs) + _limit_violation(self)


def _limit_violation(walk) -> list[Violation]:
    """The gaps a walk left open when it reached its limit of poses, as one violation."""
    if walk.stopped_at is None:
        return []
    k, f = walk.stopped_at
    return [Violation(3, UNCERTIFIED, f"the path check reached its limit of {walk.limit} "
                      f"(bisection included) with {counted(walk.open_gaps, 'gap')} not "
                      f"certified, "
                      f"the first on segment {k} at fraction {f:.4g}; an uncertified gap is not "
                      "feasible (a path that grazes many obstacles at touching distance costs "
                      "the most poses)", segment=k, fraction=float(f))]


def _run_violations(scene: Scene, runs: list[dict]) -> list[Violation]:
    """One violation per run of overlapping samples of one owner, in path order, at its
    deepest sample."""
    obstacles = scene.obstacles
    out = []
    for run in sorted(runs, key=lambda r: r["order"]):
        s, depth, key = run["deepest"], run["depth"], run["key"]
        first, last = run["first"], run["last"]
        where = (f"on segment {s.segment} at fraction {s.fraction:.4g}, robot at "
                 f"{_fmt_state(s.pose)}")
        if first is not last:
            where += (f" (overlapping from segment {first.segment} at {first.fraction:.4g} "
                      f"to segment {last.segment} at {last.fraction:.4g})")
        by = f"by {depth:.4g} m" if math.isfinite(depth) else \
            "(its distance is not a number; counted as a collision)"
        if key == _WORKSPACE_KEY:
            kind, names = WORKSPACE, []
            msg = f"the robot leaves the workspace {by} {where}"
        else:
            kind, name = ROBOT_COLLISION, obstacles[key[1]].name
            names = [name]
            what = "fixed obstacle" if key[0] == FIXED else "obstacle"
            msg = f"the robot overlaps {what} {name!r} {by} {where}"
        out.append(Violation(3, kind, msg, names, s.segment, float(s.fraction),
                             [float(v) for v in s.pose], float(depth)))
    return out


# ------------------------------------------------------------------------------------------------
# Condition 3, batched: many poses per call
# ------------------------------------------------------------------------------------------------


class _Clearances:
    """The robot's clearance to each owner within the query distance at many poses at once: the
    batched form of ``_PathChecker.clearances``, every pair in the plane
    (``mdmp_drake.plane_distances``; for disc-disc and disc-box pairs the same closed forms
    Drake evaluates), and the workspace walls as half-planes, which bound the wall boxes from
    below: the boxes lie outside the workspace, and a signed distance can only grow when the
    set shrinks.

    Calling it with poses (P x 3) gives a (P x K) matrix over ``keys`` (the owners of the pieces
    in index order, then the workspace), inf where the owner is beyond the query distance and
    -inf where a distance is NaN (a collision, never "beyond reach").
    """

    def __init__(self, scene: Scene, robot: list[_Piece], pieces: list[_Piece], reach: float,
                 touch: float):
        self.workspace = scene.workspace
        self.reach = reach
        self.touch = touch
        self.robot = robot
        #: Vertex pairs evaluated so far, and the most allowed (see MAX_WORK; passing it
        #: raises ``_WorkLimit``).
        self.work = 0
        self.max_work = math.inf
        self.discs = all(rp.disc for rp in robot)
        self.centred = self.discs and all(not np.any(rp.centre) for rp in robot)
        self.robot_tables = [None if rp.disc else Polygons.stack([_edges(rp)]) for rp in robot]
        self.robot_vertices = sum(_vertex_count(rp) for rp in robot)
        self.keys = [*sorted({p.key for p in pieces}, key=lambda k: k[1]), _WORKSPACE_KEY]
        self.col = col = {k: j for j, k in enumerate(self.keys)}  # owner key -> column
        self.groups = []  # (centres, radii, columns, Polygons or None for discs)
        for disc in (True, False):
            group = [p for p in pieces if p.disc == disc]
            if group:
                self.groups.append((np.array([p.centre for p in group]),
                                    np.array([p.radius for p in group]),
                                    np.array([col[p.key] for p in group], int),
                                    None if disc else Polygons.stack([_edges(p) for p in group])))

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        out = np.full((len(poses), len(self.keys)), math.inf)
        if not len(poses):
            return out
        rot, shift = rotations(poses[:, 2]), poses[:, :2]
        for rp, table in zip(self.robot, self.robot_tables, strict=True):
            centres = rot @ rp.centre + shift
            for oc, radii, cols, polys in self.groups:
                gap = (np.hypot(*(centres[:, None, :] - oc[None, :, :]).transpose(2, 0, 1))
                       - radii[None, :] - rp.radius)
                at, of = np.nonzero(~(gap > self.reach))
                if not len(at):
                    continue
                cost = _vertex_count(rp) * (1 if polys is None else polys.starts.shape[1])
                self._spend(len(at) * cost)
                step = max(1, PAIR_CHUNK // cost)
                for s in range(0, len(at), step):
                    at_, of_ = (x[s:s + step] for x in (at, of))
                    if polys is None and table is None:
                        d = gap[at_, of_]
                    elif polys is None:  # robot polygon, obstacle disc: in the robot frame
                        local = np.einsum("kji,kj->ki", rot[at_], oc[of_] - shift[at_])
                        d = disc_polygon(local, radii[of_], table)
                    elif table is None:
                        d = disc_polygon(centres[at_], np.full(len(at_), rp.radius),
                                         polys.take(of_))
                    else:
                        d = polygon_polygon(table.moved(rot[at_], shift[at_]), polys.take(of_))
                    np.minimum.at(out, (at_, cols[of_]), np.where(np.isnan(d), -math.inf, d))
        self._spend(len(poses) * self.robot_vertices)
        out[:, -1] = self._workspace(poses, rot, shift)
        out[np.isnan(out)] = -math.inf
        out[out > self.reach] = math.inf
        return out

    def _spend(self, pairs: int) -> None:
        """Count vertex pairs about to be evaluated; ``_WorkLimit`` past ``max_work``."""
        self.work += pairs
        if self.work > self.max_work:
            raise _WorkLimit

    def straight(self, traj: np.ndarray, seg: np.ndarray) -> np.ndarray:
        """Which segments every robot shape crosses by a translation: a segment that does not
        turn, or any segment for a robot of discs at the robot origin."""
        if self.centred:
            return np.ones(len(seg), bool)
        last = len(traj) - 1
        return traj[seg, 2] == traj[np.minimum(seg + 1, last), 2]

    def swept_clear(self, a: np.ndarray, b: np.ndarray, pair: np.ndarray, col: np.ndarray
                    ) -> np.ndarray:
        """Whether the robot, moving straight from pose a[pair[i]] to b[pair[i]] (only where
        ``straight`` holds), stays within the touching tolerance of owner ``keys[col[i]]``
        all along: for a disc, the exact distance of its swept capsule (its centre's segment)
        to each of the owner's pieces, minus the radius; for a polygon, the separating-axis
        gap of its swept hull (``_swept_gap``); at least -touch (NaN never is). The workspace
        column passes: a shape's clearance to the boundary is concave along a translation, so
        its ends bound it."""
        out = np.ones(len(pair), bool)
        rot_a, rot_b = rotations(a[:, 2]), rotations(b[:, 2])
        for oc, radii, cols, polys in self.groups:
            at, of = np.nonzero(col[:, None] == cols[None, :])
            if not len(at):
                continue
            g = pair[at]
            for rp in self.robot:
                cost = (_vertex_count(rp) + 2 + (1 if polys is None else
                                                 polys.starts.shape[1]))**2
                self._spend(len(at) * cost)
                if not rp.disc:
                    step = max(1, PAIR_CHUNK // cost)
                    for s in range(0, len(at), step):
                        at_, of_, g_ = at[s:s + step], of[s:s + step], g[s:s + step]
                        d = _swept_gap(rp, rot_a[g_], a[g_, :2], b[g_, :2] - a[g_, :2],
                                       oc[of_], radii[of_],
                                       None if polys is None else polys.take(of_))
                        out[at_[~(d >= -self.touch)]] = False
                    continue
                ca = rot_a[g] @ rp.centre + a[g, :2]
                cb = rot_b[g] @ rp.centre + b[g, :2]
                if polys is None:
                    d = segment_points(ca, cb, oc[of]) - radii[of] - rp.radius
                else:
                    d = segment_polygon(ca, cb, polys.take(of)) - rp.radius
                out[at[~(d >= -self.touch)]] = False
        return out

    def _workspace(self, poses: np.ndarray, rot: np.ndarray, shift: np.ndarray) -> np.ndarray:
        """Signed distance of the robot to the workspace boundary (as ``_workspace_clearance``
        and ``_point_outside``)."""
        xmin, xmax, ymin, ymax = self.workspace
        best = np.full(len(poses), math.inf)
        for rp in self.robot:
            pts = rp.centre[None, :] if rp.disc else rp.vertices
            placed = np.einsum("kij,mj->kmi", rot, pts) + shift[:, None, :]
            x, y = placed[..., 0], placed[..., 1]
            inside = np.minimum(np.minimum(x - xmin, xmax - x), np.minimum(y - ymin, ymax - y))
            best = np.minimum(best, inside.min(axis=1) - (rp.radius if rp.disc else 0.0))
        x, y = poses[:, 0], poses[:, 1]
        outside = np.maximum(np.maximum(xmin - x, x - xmax), np.maximum(ymin - y, y - ymax))
        return np.where(outside > self.touch, np.minimum(best, -outside), best)


def _swept_gap(rp: _Piece, rot: np.ndarray, shift: np.ndarray, move: np.ndarray,
               centres: np.ndarray, radii: np.ndarray, polys: Polygons | None) -> np.ndarray:
    """(K,) a lower bound on the signed distance between the robot polygon ``rp`` swept by a
    translation and obstacle piece k: rp at rotation rot[k] (K, 2, 2) and shift[k], moved by
    move[k]; the obstacle a disc (centres[k], radii[k]) or polygons[k].

    The swept hull's edge normals are rp's and the motion's normal, so the largest gap between
    the two projections over those axes and the obstacle polygon's normals is the exact signed
    distance where they overlap and a positive number where they do not (separating axes);
    against a disc it is a lower bound (the axis to the nearest vertex is not taken)."""
    verts = np.einsum("kij,mj->kmi", rot, rp.vertices) + shift[:, None, :]
    normals = np.einsum("kij,mj->kmi", rot, rp.normals)
    length = np.hypot(move[:, 0], move[:, 1])
    side = np.stack([-move[:, 1], move[:, 0]], axis=1) / np.where(length > 0, length, 1.0)[:, None]
    side = np.where((length > 0)[:, None], side, normals[:, 0, :])  # never a zero axis
    axes = [normals, side[:, None, :]] + ([] if polys is None else [polys.normals])
    axes = np.concatenate(axes, axis=1)  # (K, q, 2)
    proj = np.einsum("kqi,kni->kqn", axes, verts)
    shift_along = np.einsum("kqi,ki->kq", axes, move)
    low = np.minimum(proj.min(axis=2), proj.min(axis=2) + shift_along)
    high = np.maximum(proj.max(axis=2), proj.max(axis=2) + shift_along)
    if polys is None:
        at = np.einsum("kqi,ki->kq", axes, centres)
        other_low, other_high = at - radii[:, None], at + radii[:, None]
    else:
        other = np.einsum("kqi,kmi->kqm", axes, polys.starts)
        other_low, other_high = other.min(axis=2), other.max(axis=2)
    return np.maximum(other_low - high, low - other_high).max(axis=1)


def _vertex_count(p: _Piece) -> int:
    """Vertices of a piece, one for a disc (the unit of MAX_WORK)."""
    return 1 if p.disc else len(p.vertices)


def _edges(p: _Piece) -> tuple:
    return p.vertices, p.edges, p.normals, p.offsets


@dc.dataclass
class _Points:
    """Poses of the walk in path order with their labels and clearances (rows of one block)."""

    segment: np.ndarray  # segment index k of the pose
    fraction: np.ndarray  # fraction within segment k, in [0, 1]
    label: np.ndarray  # (segment, fraction) as reported: a knot x_{k+1} starts segment k + 1
    clear: np.ndarray  # (P x K) clearances, inf beyond the query distance


class _BatchWalk:
    """The walk of ``_PathChecker.walk`` with the poses of up to ``BATCH_POSES`` checks taken at
    once: the same poses (every knot; ``counts[k]`` even steps on each segment that is not
    ``far`` or has something within the query distance at an end; the gaps the certificate
    leaves open bisected, level by level), the same certificate and touching rule, and the same
    runs of violations per owner in path order (ties at one pose in owner index order). The
    walk stops after the block in which the first ``max_violations`` runs are all closed and
    another begins; ``checks`` counts the distinct poses checked (a far segment sampled densely
    checks its end pose once, where ``_PathChecker`` checks it twice).
    """

    def __init__(self, scene: Scene, clear: _Clearances, max_violations: int, min_gap: float,
                 max_poses: int, max_work: int = MAX_WORK):
        self.clear = clear
        self.max_work = max_work
        clear.max_work = max_work
        self._where = (0, 0.0)  # where the poses being evaluated begin (segment, fraction)
        self.limit = f"{max_poses} poses"  # the limit named when the walk stops at one
        self.scene = scene
        self.reach = clear.reach
        self.touch = clear.touch
        self.min_gap = min_gap
        self.max_poses = max_poses
        self.open_gaps = 0  # gaps left uncertified when the limit stopped the walk
        self.stopped_at: tuple[int, float] | None = None
        self.max_violations = max_violations
        self.checks = 0
        self.touching = 0
        self.min_clearance = math.inf
        self.runs: list[dict] = []
        self.open: dict[int, dict] = {}  # column -> run
        self.emitted = 0

    def _eval(self, poses: np.ndarray) -> np.ndarray:
        """Clearances at the poses (P x 3), ``BATCH_POSES`` at a time; counted as checks."""
        out = np.concatenate([self.clear(poses[s:s + BATCH_POSES])
                              for s in range(0, len(poses), BATCH_POSES)] or
                             [np.zeros((0, len(self.clear.keys)))])
        self.checks += len(poses)
        seen = out[np.isfinite(out)]
        if seen.size:
            self.min_clearance = min(self.min_clearance, float(seen.min()))
        return out

    def walk(self, traj: np.ndarray, motions: np.ndarray, counts: np.ndarray,
             far: np.ndarray) -> None:
        """Check the path in order (arguments as ``_PathChecker.walk``)."""
        try:
            knots = self._eval(traj)
            if len(traj) == 1:
                self._emit(np.zeros(1, int), np.zeros(1), knots, traj)
            else:
                near_end = np.isfinite(knots).any(axis=1)
                self._segments(traj, motions, counts, ~far | near_end[:-1] | near_end[1:],
                               knots)
        except _WorkLimit:
            # What is left of the path from the poses being evaluated is not certified.
            self.limit = f"{self.max_work:,} vertex pairs"
            self.stopped_at = None
            self._stop(np.array([self._where[0]]), np.array([self._where[1]]))
        self.runs += self.open.values()
        self.open = {}
        self.runs = sorted(self.runs, key=lambda r: (r["order"], r["column"]))
        self.runs = self.runs[:self.max_violations]

    def _segments(self, traj: np.ndarray, motions: np.ndarray, counts: np.ndarray,
                  dense: np.ndarray, knots: np.ndarray) -> None:
        """The walk over segments, ``BATCH_POSES`` poses of the even steps at a time."""
        flat = _flat_points(motions, counts, dense)
        last = len(traj) - 1
        prev = np.full((1, knots.shape[1]), math.inf)  # nothing before the first pose
        for t0 in range(0, len(flat["segment"]), BATCH_POSES):
            seg, frac, fa, g, knot = (flat[k][t0:t0 + BATCH_POSES] for k in
                                      ("segment", "fraction", "left", "gap", "knot"))
            clear = np.empty((len(seg), knots.shape[1]))
            at_knot = knot >= 0
            clear[at_knot] = knots[knot[at_knot]]
            self._where = (int(seg[0]), float(np.nan_to_num(fa[0])))
            clear[~at_knot] = self._eval(_poses(traj, seg[~at_knot], frac[~at_knot]))
            left = np.concatenate([prev, clear[:-1]])
            prev = clear[-1:]
            gaps = np.flatnonzero(np.isfinite(g))
            mseg, mfrac, mclear = self._bisect(traj, left[gaps], clear[gaps], seg[gaps],
                                               fa[gaps], frac[gaps], g[gaps])
            starts = (knot > 0) & (knot < last)  # knot x_{k+1} is reported as segment k + 1
            label_seg = np.concatenate([np.where(starts, knot, seg), mseg])
            label_frac = np.concatenate([np.where(starts, 0.0, frac), mfrac])
            order = np.lexsort((label_frac, label_seg))
            self._emit(label_seg[order], label_frac[order],
                       np.concatenate([clear, mclear])[order], traj)
            if self._enough() or self.stopped_at is not None:
                return


    def _certified(self, traj, left: np.ndarray, right: np.ndarray, seg, fa, fb,
                   g: np.ndarray) -> np.ndarray:
        """Which gaps (clearances at their ends, motion bounds g) the certificate closes: the
        Lipschitz bound for every owner, or, on a gap the robot's discs cross in straight
        lines, the exact swept clearance for the owners the bound leaves open
        (``_Clearances.swept_clear``)."""
        tol = self.touch
        ca, cb = np.minimum(left, self.reach), np.minimum(right, self.reach)
        open_ = ~((ca < -tol) | (cb < -tol) | (ca + cb + 2.0 * tol >= g[:, None]))
        ok = ~open_.any(axis=1)
        rows = np.flatnonzero(~ok & self.clear.straight(traj, seg))
        if len(rows):
            pair, col = np.nonzero(open_[rows])
            clear = self.clear.swept_clear(_poses(traj, seg[rows], fa[rows]),
                                           _poses(traj, seg[rows], fb[rows]), pair, col)
            good = np.ones(len(rows), bool)
            good[pair[~clear]] = False
            ok[rows[good]] = True
        return ok

    def _bisect(self, traj, left, right, seg, fa, fb, g) -> tuple:
        """Certify the gaps; bisect those left open, level by level, down to ``min_gap`` (the
        rest count as touching). Returns the midpoints' (segments, fractions, clearances)."""
        found = [(np.zeros(0, int), np.zeros(0), np.zeros((0, left.shape[1])))]
        while len(g):
            ok = self._certified(traj, left, right, seg, fa, fb, g)
            stuck = ~ok & (g <= self.min_gap)
            self.touching += int(stuck.sum())
            split = ~(ok | stuck)
            left, right, seg, fa, fb, g = (a[split] for a in (left, right, seg, fa, fb, g))
            if not len(g):
                break
            if self.checks + len(g) > self.max_poses:
                self._stop(seg, fa)
                break
            fm = 0.5 * (fa + fb)
            first = int(np.lexsort((fa, seg))[0])
            self._where = (int(seg[first]), float(fa[first]))
            mid = self._eval(_poses(traj, seg, fm))
            found.append((seg, fm, mid))
            left, right = np.concatenate([left, mid]), np.concatenate([mid, right])
            seg, fa, fb = np.r_[seg, seg], np.r_[fa, fm], np.r_[fm, fb]
            g = 0.5 * np.r_[g, g]
        return tuple(np.concatenate(parts) for parts in zip(*found, strict=True))

    def _stop(self, seg: np.ndarray, fa: np.ndarray) -> None:
        """The limit of poses is reached with the gaps (segments, left fractions) open."""
        self.open_gaps += len(seg)
        first = int(np.lexsort((fa, seg))[0])
        if self.stopped_at is None:
            self.stopped_at = (int(seg[first]), float(fa[first]))

    def _emit(self, segment: np.ndarray, fraction: np.ndarray, clear: np.ndarray,
              traj: np.ndarray) -> None:
        """Take the next poses in path order; merge runs of violations per owner."""
        bad = clear < -self.touch
        n = len(bad)

        def sample(i: int) -> _Sample:
            return _Sample(int(segment[i]), float(fraction[i]),
                           _poses(traj, segment[i:i + 1], fraction[i:i + 1])[0], {})

        for c in sorted(set(self.open) | set(np.flatnonzero(bad.any(axis=0)).tolist())):
            mask = bad[:, c]
            if c in self.open and not (n and mask[0]):
                self.runs.append(self.open.pop(c))
            edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
            for s, e in zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True):
                deepest = s + int(np.argmax(-clear[s:e, c]))
                depth = -float(clear[deepest, c])
                run = self.open.pop(c, None) if s == 0 else None
                if run is None:
                    first = sample(s)
                    run = {"key": self.clear.keys[c], "column": c, "depth": depth,
                           "deepest": sample(deepest) if deepest != s else first,
                           "first": first, "order": self.emitted + s}
                    run["last"] = first if e - 1 == s else sample(e - 1)
                else:
                    run["last"] = sample(e - 1)
                    if depth > run["depth"]:
                        run["depth"], run["deepest"] = depth, sample(deepest)
                if e < n:
                    self.runs.append(run)
                else:
                    self.open[c] = run
        self.emitted += n

    def _enough(self) -> bool:
        """Whether the first ``max_violations`` runs in path order are closed and another
        began."""
        runs = sorted(self.runs + list(self.open.values()),
                      key=lambda r: (r["order"], r["column"]))
        if len(runs) <= self.max_violations:
            return False
        still = {id(r) for r in self.open.values()}
        return not any(id(r) in still for r in runs[:self.max_violations])

    def violations(self) -> list[Violation]:
        return _run_violations(self.scene, self.runs) + _limit_violation(self)


def _flat_points(motions: np.ndarray, counts: np.ndarray, dense: np.ndarray) -> dict:
    """The walk's even steps in path order: the first knot, then on each segment k the
    ``counts[k]`` steps j / n of a dense segment (the last one knot x_{k+1}), or only knot
    x_{k+1}. Arrays: segment, fraction, left (the fraction of the previous step on a dense
    segment), gap (the motion bound from the previous step, nan where none is certified) and
    knot (the knot index, -1 between knots)."""
    per = np.where(dense, counts, 1)
    seg = np.repeat(np.arange(len(per)), per)
    j = np.arange(len(seg)) - np.repeat(np.cumsum(per) - per, per) + 1
    n = per[seg]
    return {"segment": np.r_[0, seg], "fraction": np.r_[0.0, np.where(j == n, 1.0, j / n)],
            "left": np.r_[np.nan, (j - 1) / n],
            "gap": np.r_[np.nan, np.where(dense[seg], motions[seg] / n, np.nan)],
            "knot": np.r_[0, np.where(j == n, seg + 1, -1)]}


def _poses(traj: np.ndarray, segment: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """Robot states at the fractions of the segments (the knots themselves at 0 and 1)."""
    a = traj[segment]
    b = traj[np.minimum(segment + 1, len(traj) - 1)]
    out = a + fraction[:, None] * (b - a)
    out[fraction >= 1.0] = b[fraction >= 1.0]
    out[fraction <= 0.0] = a[fraction <= 0.0]
    return out


# ------------------------------------------------------------------------------------------------
# Entry points
# ------------------------------------------------------------------------------------------------


def _check_resolution(resolution) -> float:
    try:
        res = float(resolution)
    except (TypeError, ValueError):
        res = math.nan
    if isinstance(resolution, bool) or not (math.isfinite(res) and res > 0):
        raise ValueError(f"resolution must be a finite number > 0, got {resolution!r}")
    return res


class Verifier:
    """Checks solutions of one scene against Definition 1, keeping between checks what does not
    depend on the solution: the obstacles' shapes in the plane at their original poses, the
    condition-2 overlaps among obstacles left in place, the last ``KEPT_VERDICTS`` verdicts
    (checking the same trajectory, displacements and tolerances again returns a copy of the
    verdict given then; a zero displacement counts as none), and, for the "scenegraph" path
    check, the Drake world, whose displacements are set for each check (it is rebuilt, holding
    more obstacles, only when a path comes within reach of one it does not hold). ``verify`` is
    the one-call form.

    Only what can come within the query distance of the robot is loaded and sampled (see
    ``within_reach``): the verdict, the violations and ``min_clearance`` are those of the full
    scene; ``checks`` counts only the poses actually checked.

    A scene that fails ``mdmp_drake.scene.validate_geometry`` (however it was built) is checked
    no further: every verdict is infeasible with one ``bad_input`` violation naming the field.

    Every check first compares a digest of the scene (``_scene_fingerprint``) with the one it
    was built from: a scene changed in place (an obstacle added, moved, resized) is loaded
    again and the kept verdicts dropped, so a verdict is always on the scene as it is then.

    Args:
        scene: the problem.
        resolution: largest motion (m) of any point of the robot between two path checks.
        queries: how the path check computes clearances, one of ``PATH_QUERIES``.
        max_poses: most poses one path check evaluates, bisection included; a walk that
            reaches it reports an ``uncertified`` violation (see the module docstring).
        max_work: most vertex pairs one "plane" path check evaluates (``MAX_WORK``); the
            same.

    Raises:
        ValueError: ``resolution`` is not a finite number > 0, ``queries`` is unknown, or
            ``max_poses`` or ``max_work`` is not a positive integer.
    """

    def __init__(self, scene: Scene, *, resolution: float = DEFAULT_RESOLUTION,
                 queries: str = "plane", max_poses: int = MAX_POSES,
                 max_work: int = MAX_WORK):
        if queries not in PATH_QUERIES:
            raise ValueError(f"queries must be one of {list(PATH_QUERIES)}, got {queries!r}")
        for name, value in (("max_poses", max_poses), ("max_work", max_work)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        self.scene = scene
        self.max_work = max_work
        self.queries = queries
        self.resolution = _check_resolution(resolution)
        self.reach = self.resolution * (1.0 + 1e-9)
        self.max_poses = max_poses
        #: Drake worlds built so far (none for the "plane" path check; one per scene unless
        #: paths reach new obstacles for "scenegraph").
        self.worlds_built = 0
        #: Checks answered with a kept verdict.
        self.reused = 0
        #: Times the scene was found changed in place and everything kept was built again.
        self.reloads = 0
        self._load()

    def _load(self) -> None:
        """Everything kept between checks, built from the scene as it is now."""
        scene = self.scene
        self._fingerprint = _scene_fingerprint(scene)
        #: Why the scene itself is not valid (empty when it is).
        self.scene_problems = _scene_problems(scene)
        valid = not self.scene_problems
        #: (touching tolerance, smallest bisected gap), m: ``scene_tolerances``.
        self.tolerances = (scene_tolerances(scene, self.resolution) if valid
                           else (PENETRATION_TOL, 0.0))
        self.extent = geometry_extent(scene.robot.geometry) if valid else 0.0
        obs = scene.obstacles if valid else []
        self._local = [[_local_piece(sh, (FIXED if ob.mode == "fixed" else OBSTACLE, i))
                        for sh in ob.geometry] for i, ob in enumerate(obs)]
        self._home = [[p.placed(ob.pose) for p in ps]
                      for ob, ps in zip(obs, self._local, strict=True)]
        self._robot = [_local_piece(s, (ROBOT, 0)) for s in scene.robot.geometry] if valid \
            else []
        if valid:
            self.scene_problems = _nonfinite_pieces(scene, self._robot, self._local)
        self._static: tuple[dict, dict, bool] | None = None
        self._world: World | None = None
        self._held: set[int] = set()
        self._verdicts: OrderedDict[bytes, Verification] = OrderedDict()

    def _reload_if_changed(self) -> None:
        """Build everything kept again when the scene was changed in place since it was built
        (an obstacle added, moved or resized after this verifier was made): a verdict is always
        the verdict on the scene as it is when ``verify`` is called."""
        now = _scene_fingerprint(self.scene)
        if now is None or now != self._fingerprint:
            self.reloads += 1
            self._load()

    def placed(self, disp: Mapping[int, np.ndarray]) -> list[_Piece]:
        """Every obstacle shape in the plane at its displaced pose."""
        out: list[_Piece] = []
        for i, home in enumerate(self._home):
            d = disp.get(i)
            if d is not None and np.any(d != 0):
                pose = displaced_pose(self.scene.obstacles[i], d)
                out += [p.placed(pose) for p in self._local[i]]
            else:
                out += home
        return out

    def verify(self, trajectory, displacements, *, goal_tolerance: float | None = None,
               goal_angle_tolerance: float | None = None, max_violations: int = 100
               ) -> Verification:
        """Check a solution; arguments and result as ``verify`` (module function)."""
        if isinstance(max_violations, bool) or not isinstance(max_violations, int) or \
                max_violations < 1:
            raise ValueError(f"max_violations must be an integer >= 1, got {max_violations!r}")
        self._reload_if_changed()
        scene = self.scene
        if self.scene_problems:
            return Verification(False, copy.deepcopy(self.scene_problems[:max_violations]), 0,
                                math.inf, 0)
        tol = _check_tolerance(goal_tolerance, scene.planner.goal_tolerance, "goal_tolerance")
        angle_tol = _check_tolerance(goal_angle_tolerance, scene.planner.goal_angle_tolerance,
                                     "goal_angle_tolerance")
        traj, problem = _parse_trajectory(trajectory)
        disp, problems = _parse_displacements(scene, displacements)
        key = None
        if problem is None and not problems:
            key = _digest(traj, disp, (tol, angle_tol, max_violations))
            if key in self._verdicts:
                self.reused += 1
                self._verdicts.move_to_end(key)
                return copy.deepcopy(self._verdicts[key])
        result = self._verify(traj, disp, [problem] if problem else [], problems, tol,
                              angle_tol, max_violations)
        if key is not None:
            self._verdicts[key] = copy.deepcopy(result)
            while len(self._verdicts) > KEPT_VERDICTS:
                self._verdicts.popitem(last=False)
        return result

    def _verify(self, traj, disp, violations: list, problems: list, tol: float,
                angle_tol: float, max_violations: int) -> Verification:
        scene = self.scene
        violations += problems
        if traj is not None:
            violations += _check_endpoints(scene, traj, tol, angle_tol)
        if len(violations) < max_violations:
            violations += self.check_obstacles(disp)
        checker = None
        if traj is not None and len(violations) < max_violations:
            found, checker = self.check_path(traj, disp, max_violations - len(violations))
            violations += found
        violations = violations[:max_violations]
        if checker is None:
            return Verification(not violations, violations, 0, math.inf, 0)
        return Verification(not violations, violations, checker.checks, checker.min_clearance,
                            checker.touching)

    # --------------------------------------------------------------------------------------------
    def check_obstacles(self, disp: Mapping[int, np.ndarray]) -> list[Violation]:
        """Condition 2: displaced obstacles clear of each other, of fixed ones, inside the
        workspace. Pairs of obstacles left in place are evaluated once per verifier."""
        scene = self.scene
        if self._static is None:
            home = [p for ps in self._home for p in ps]
            movable = np.array([p.key[0] != FIXED for p in home], bool)
            worst, complete = _pair_overlaps(home, np.flatnonzero(movable), movable,
                                             self.tolerances[0], self.max_work)
            origins = {}
            for i, ps in enumerate(self._home):
                if scene.obstacles[i].mode != "fixed" and not self._well_inside(i, ps):
                    worst, origins = self._note_workspace(worst, origins, i, ps, None)
            self._static = (worst, origins, complete)
        moved = {i for i, d in disp.items() if np.any(d != 0)}
        static, static_origins, complete = self._static
        worst = {k: v for k, v in static.items() if not (moved & set(k[1:]) if k[0] != WORKSPACE
                                                          else k[1] in moved)}
        origins = {i: xy for i, xy in static_origins.items() if i not in moved}
        if moved:
            pieces = self.placed(disp)
            mine = np.array([p.key[1] in moved for p in pieces], bool)
            found, done = _pair_overlaps(pieces, np.flatnonzero(mine), mine, self.tolerances[0],
                                         self.max_work)
            complete &= done
            for key, distance in found.items():
                worst[key] = min(worst.get(key, math.inf), distance)
            for i in moved:
                own = [p for p, m in zip(pieces, mine, strict=True) if m and p.key[1] == i]
                worst, origins = self._note_workspace(worst, origins, i, own, disp[i])
        out = _obstacle_violations(scene, worst, origins)
        if not complete:
            out.append(Violation(2, UNCERTIFIED, "the obstacle pairs check reached its limit of "
                                 f"{self.max_work:,} vertex pairs with pairs of obstacles not "
                                 "checked; an unchecked pair is not feasible (many obstacles "
                                 "of many vertices close together cost the most)"))
        return out

    def _well_inside(self, i: int, pieces: list[_Piece]) -> bool:
        """Whether obstacle i at home is surely inside the workspace: its origin inside, and
        every piece's bounding circle (which holds its vertices) inside."""
        xmin, xmax, ymin, ymax = self.scene.workspace
        x, y = self.scene.obstacles[i].pose[:2]
        return _point_outside(x, y, self.scene.workspace) <= 0.0 and all(
            min(p.centre[0] - xmin, xmax - p.centre[0], p.centre[1] - ymin,
                ymax - p.centre[1]) >= p.radius for p in pieces)

    def _note_workspace(self, worst: dict, origins: dict, i: int, pieces, d
                        ) -> tuple[dict, dict]:
        if d is None:
            d = np.asarray(zero_displacement(self.scene.obstacles[i].mode))
        clearance, origin = _outside_workspace(self.scene, i, pieces, d, self.tolerances[0])
        if clearance < -self.tolerances[0]:
            worst[(WORKSPACE, i)] = clearance
            origins[i] = origin
        return worst, origins

    # --------------------------------------------------------------------------------------------
    def within_reach(self, traj: np.ndarray, pieces: list[_Piece]
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(piece mask, segment mask): the obstacle pieces and the path segments (or the single
        state) where the robot can come within the query distance of something.

        Proof: every robot point lies within ``extent`` R of the robot origin, which moves along
        the straight chord of each segment in (x, y); a piece lies in its bounding circle (c,
        r). So a piece whose circle centre is farther than R + r + reach from a segment's chord
        is beyond the query distance of the robot all along that segment; and the robot stays
        farther than reach from the workspace boundary along a segment whose two ends keep
        their R-disc that far inside (the distance to the boundary of a rectangle, from inside
        it, is concave along a chord). ``PRUNE_MARGIN`` is added to every bound for rounding.
        The chord distances are computed 64 segments at a time, for the centres within the
        bound of those segments' bounding box only (a centre farther than the bound from the
        box along x or y is farther than it from every chord in the box).
        """
        a = traj[:-1, :2] if len(traj) > 1 else traj[:, :2]
        b = traj[1:, :2] if len(traj) > 1 else traj[:, :2]
        centres = np.array([p.centre for p in pieces]).reshape(-1, 2)
        thr = self.extent + np.array([p.radius for p in pieces]) + self.reach + PRUNE_MARGIN
        near_piece = np.zeros(len(pieces), bool)
        near_seg = np.zeros(len(a), bool)
        for s in range(0, len(a), 64):
            # Only centres within thr of the segments' bounding box can be within thr of one.
            ends = np.concatenate([a[s:s + 64], b[s:s + 64]])
            # A bound that is not a number proves nothing: such a piece counts as near.
            box = np.flatnonzero(~((centres < ends.min(axis=0) - thr[:, None]) |
                                   (centres > ends.max(axis=0) + thr[:, None])).any(axis=1))
            hit = ~(segment_distances(centres[box], a[s:s + 64], b[s:s + 64]) > thr[None, box])
            near_piece[box] |= hit.any(axis=0)
            near_seg[s:s + 64] = hit.any(axis=1)
        xmin, xmax, ymin, ymax = self.scene.workspace
        inside = np.minimum.reduce([traj[:, 0] - xmin, xmax - traj[:, 0], traj[:, 1] - ymin,
                                    ymax - traj[:, 1]])
        wall = inside - self.extent <= self.reach + PRUNE_MARGIN
        near_seg |= wall[:-1] | wall[1:] if len(traj) > 1 else wall
        return near_piece, near_seg

    def _path_world(self, needed: set[int], disp: Mapping[int, np.ndarray]) -> World:
        if self._world is None or not needed <= self._held:
            self._held |= needed
            self._world = World(self.scene, robot_copies=1, obstacle_pairs=False,
                                robot_fixed_pairs=True, obstacles=self._held, illustrate=False)
            _exclude_inexact_pairs(self._world)
            self.worlds_built += 1
        world = self._world
        world.reset_displacements()
        world.set_displacements({i: d for i, d in disp.items() if i in self._held})
        return world

    def check_path(self, traj: np.ndarray, disp: Mapping[int, np.ndarray], max_violations: int
                   ) -> tuple[list[Violation], "_PathChecker | _BatchWalk | None"]:
        """Condition 3 along the continuous path (see the module docstring)."""
        with np.errstate(over="ignore", invalid="ignore"):
            steps = np.diff(traj, axis=0)
            motions = np.hypot(steps[:, 0], steps[:, 1]) + self.extent * np.abs(steps[:, 2])
            counts = np.maximum(1.0, np.ceil(motions / self.resolution))
            total = float(counts.sum()) + 1.0
        most = min(MAX_CHECKS, self.max_poses)
        if not (math.isfinite(total) and total <= most):
            return [Violation(
                3, BAD_INPUT, f"trajectory: the path needs {total:.3g} checks at resolution "
                f"{self.resolution:g} m (at most {most}); a state is far outside the "
                "workspace or turns through an absurd angle")], None
        pieces = self.placed(disp)
        near_piece, near_seg = self.within_reach(traj, pieces)
        near = [p for p, m in zip(pieces, near_piece, strict=True) if m]
        if self.queries == "plane":
            checker = _BatchWalk(self.scene, _Clearances(self.scene, self._robot, near,
                                                         self.reach, self.tolerances[0]),
                                 max_violations, self.tolerances[1], self.max_poses,
                                 self.max_work)
        else:
            world = self._path_world({p.key[1] for p in near}, disp)
            checker = _PathChecker(self.scene, world, self._robot, near, self.resolution,
                                   max_violations, self.tolerances, self.max_poses)
        checker.walk(traj, motions, counts.astype(int), ~near_seg)
        return checker.violations(), checker


def _scene_fingerprint(scene) -> bytes | None:
    """A digest of everything in the scene (its pickle), or None when it cannot be pickled
    (then nothing kept is trusted: every check builds again). About 0.1 ms for ias, 3 ms at
    1,000 obstacles, against a check's milliseconds."""
    try:
        return hashlib.blake2b(pickle.dumps(scene, protocol=5), digest_size=20).digest()
    except Exception:  # anything unpicklable: rebuild rather than trust
        return None


def _digest(traj: np.ndarray, disp: Mapping[int, np.ndarray], settings: tuple) -> bytes:
    """A key of one solution: the states, the non-zero displacements and the settings."""
    h = hashlib.blake2b(digest_size=20)
    h.update(repr((traj.shape, settings)).encode())
    h.update(np.ascontiguousarray(traj, float).tobytes())
    for i in sorted(disp):
        if np.any(disp[i] != 0):
            h.update(repr((i, disp[i].shape)).encode())
            h.update(np.ascontiguousarray(disp[i], float).tobytes())
    return h.digest()


def verify(scene: Scene, trajectory, displacements, *, resolution: float = DEFAULT_RESOLUTION,
           goal_tolerance: float | None = None, goal_angle_tolerance: float | None = None,
           max_violations: int = 100) -> Verification:
    """Check a solution against Definition 1.

    Args:
        scene: the problem.
        trajectory: (N x 3) robot states (x, y, theta), N >= 1; the path is piecewise linear
            between them (see the module docstring).
        displacements: obstacle name -> [dx, dy] (translate) or [dtheta] / a number (rotate);
            missing names are not displaced. None means no displacement.
        resolution: largest motion (m) of any point of the robot between two path checks.
        goal_tolerance: position tolerance (m) at start and goal; default
            ``scene.planner.goal_tolerance``.
        goal_angle_tolerance: heading tolerance (rad, compared modulo 2 pi) at start and goal;
            default ``scene.planner.goal_angle_tolerance``.
        max_violations: report at most this many violations; the path walk stops at the first
            violation beyond them (the runs already open are followed to their deepest point).

    Returns:
        The verification. Bad input (a malformed or non-finite trajectory, an unknown obstacle
        name, a displacement of the wrong length or not finite) is reported as a violation, never
        raised. Several checks of one scene are cheaper through one ``Verifier``.

    Raises:
        ValueError: ``resolution``, the tolerances or ``max_violations`` are out of range.
    """
    return Verifier(scene, resolution=resolution).verify(
        trajectory, displacements, goal_tolerance=goal_tolerance,
        goal_angle_tolerance=goal_angle_tolerance, max_violations=max_violations)


def format_violations(verification: Verification) -> str:
    """A readable multi-line summary of a verification."""
    v = verification
    clearance = (f"{v.min_clearance:.4g} m" if math.isfinite(v.min_clearance)
                 else "nothing within reach")
    stats = f"{v.checks} poses checked, min clearance {clearance}"
    if v.touching_gaps:
        stats += f", {v.touching_gaps} gaps accepted as touching"
    if v.feasible:
        return f"feasible ({stats})"
    n = len(v.violations)
    lines = [f"infeasible: {n} violation{'s' if n != 1 else ''} ({stats})"]
    for i, x in enumerate(v.violations, 1):
        lines.append(f"  {i}. [condition {x.condition}, {x.kind}] {x.message}")
    return "\n".join(lines)


__all__ = [
    "DEFAULT_RESOLUTION",
    "MAX_CHECKS",
    "MIN_GAP_DIVISOR",
    "PENETRATION_TOL",
    "PRUNE_MARGIN",
    "Verification",
    "Verifier",
    "Violation",
    "format_violations",
    "verify",
]
