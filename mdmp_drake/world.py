"""The Drake world of a scene: a MultibodyPlant + SceneGraph and the geometry queries on it.

The planar problem lives in 3-D: every shape is a prism symmetric about the plane z = 0, and a
disc is a ``Sphere`` centred in that plane (exact in the plane, and sphere pairs are the cheapest
and most accurate in SceneGraph). A prism's height is ``PRISM_HEIGHT_FACTOR`` times its in-plane
diameter. Two shapes can penetrate in the plane by at most half the sum of their in-plane
diameters, while their overlap along z is half the sum of their heights, which this factor keeps
strictly larger: so the minimum-translation (penetration) direction always lies in the plane.
Heights are kept no larger than that because FCL bounds a rotating shape by its bounding sphere
in the broad phase.

Joints make every displacement part of the plant's q:
- the robot (and, for the planner, ``robot_copies`` copies of it) on a ``PlanarJoint`` (x, y,
  theta);
- a ``translate`` obstacle on two prismatic joints (dx, dy) at its original pose;
- a ``rotate`` obstacle on a revolute joint about z at its pose origin (dtheta);
- a ``planar`` obstacle on both: the two prismatic joints, then the revolute joint (dx, dy,
  dtheta);
- ``fixed`` obstacles and the four workspace walls welded to the world.

The planner's overlap penalty is read from SceneGraph queries on a World (signed distance;
for a robot of centred spheres among spheres, boxes and cylinders, the penetration query, which
gives the same depths and normals there: ``mdmp_drake.overlap``); the refinement's candidate
checks and the polish's clearances use exact planar distances (``candidate_checks``,
``pair_clearance``). Penetration depths are exact or accurate to ~1e-6 m for every
shape pair; positive distances between boxes and polygons come from FCL's generic convex method
and may be overstated, which never hides an overlap. The verifier therefore computes those pairs
exactly in the plane (``mdmp_drake.verify``).
"""

import dataclasses as dc
import itertools
import math
from collections.abc import Iterable, Sequence

import numpy as np
from pydrake.geometry import (
    Box as DrakeBox,
)
from pydrake.geometry import (
    Capsule,
    CollisionFilterDeclaration,
    Convex,
    GeometryId,
    GeometrySet,
    ProximityProperties,
    Rgba,
    SceneGraph,
    Sphere,
)
from pydrake.geometry import (
    Cylinder as DrakeCylinder,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import (
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
)
from pydrake.systems.framework import Diagram, DiagramBuilder

from mdmp_drake.geometry import (
    ROTATING,
    TRANSLATING,
    displaced_pose,
    geometry_extent,
    rotation_2d,
    shape_vertices,
)
from mdmp_drake.scene import Box, Disc, Obstacle, Scene, SceneError, Shape

#: Prism height as a multiple of the shape's in-plane diameter (see the module docstring).
PRISM_HEIGHT_FACTOR = 1.25
#: Thickness of the workspace walls as a multiple of the largest shape diameter in the scene.
WALL_THICKNESS_FACTOR = 2.0
#: Height of the illustration prisms, in meters (drawing only).
ILLUSTRATION_HEIGHT = 0.05
#: Tolerance of the start/goal check against fixed geometry, in meters: FCL's penetration depth for
#: touching convex shapes is accurate to about 1e-9 m; a robot placed exactly against a wall counts
#: as clear.
CONTACT_TOL = 1e-7
#: Largest robot turn (rad) one swept hull covers: a segment turning more is split into equal
#: parts, which keeps the rotation bound of ``swept_hulls`` (extent * turn^2 / 8) below
#: 0.32 mm per meter of robot extent.
HULL_MAX_TURN = 0.05
#: Sides of the polygon that stands in for the rotation bound's disc at each hull vertex (it
#: circumscribes the disc).
HULL_ROUND_SIDES = 8

#: Every body's inertia (nothing here is simulated; a plant needs one).
_INERTIA = SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1)

ROBOT_RGBA = Rgba(0.95, 0.55, 0.1, 1.0)
MOVABLE_RGBA = Rgba(0.6, 0.6, 0.6, 0.8)
FIXED_RGBA = Rgba(0.2, 0.2, 0.25, 1.0)
WALL_RGBA = Rgba(0.35, 0.35, 0.4, 1.0)

# Kinds of geometry owner.
ROBOT = "robot"
OBSTACLE = "obstacle"
FIXED = "fixed"
WALL = "wall"
GHOST = "ghost"


def internal_name(name: str) -> str:
    """A user name made safe and unambiguous inside Drake and meshcat names.

    Letters and digits stay; every other character (``_`` included) becomes ``_`` and its code
    point in six upper-case hex digits (``crate_x`` -> ``crate_00005Fx``). The map is injective,
    and in its output every ``_`` is followed by an upper-case hex digit, so a suffix that starts
    with ``_`` and a lower-case letter (``_x``, ``_dx``, ``_dtheta``, ``_g0``) can never turn one
    obstacle's internal name into another's.
    """
    return "".join(c if c.isascii() and c.isalnum() else f"_{ord(c):06X}" for c in name)


def shape_pose(shape: Shape) -> RigidTransform:
    """Pose of a shape in its body frame (from the shape's offset x, y, theta)."""
    return planar_transform(shape.offset)


def planar_transform(pose: Sequence[float]) -> RigidTransform:
    """The 3-D pose of a planar pose (x, y, theta): a turn about z and a shift in the plane."""
    return RigidTransform(RotationMatrix.MakeZRotation(float(pose[2])),
                          [float(pose[0]), float(pose[1]), 0.0])


def shape_diameter(shape: Shape) -> float:
    """In-plane diameter of a shape (largest distance between two of its points), in meters."""
    if isinstance(shape, Disc):
        return 2.0 * shape.radius
    return point_set_diameter(shape_vertices(shape))


def point_set_diameter(points: np.ndarray) -> float:
    """Largest distance between two of ``points`` (n x 2): the same float as
    ``float(np.sqrt(((v[:, None] - v[None]) ** 2).sum(-1)).max())``, for less (each pair's
    dx^2 + dy^2 summed in that order, and sqrt, being monotone, taken once of the largest)."""
    v = np.asarray(points, float)
    dx = v[:, None, 0] - v[None, :, 0]
    dy = v[:, None, 1] - v[None, :, 1]
    return math.sqrt(float((dx * dx + dy * dy).max()))


def convex_vertices(shape) -> np.ndarray:
    """The vertices (n x 3, in the shape's frame) of a Drake ``Convex`` shape's hull, in
    SceneGraph's order (one call per vertex: ``World.hull_vertices`` reads each once per
    world)."""
    hull = shape.GetConvexHull()
    return np.array([hull.vertex(k) for k in range(hull.num_vertices())])


def drake_shape(shape: Shape, *, label: str, height: float | None = None):
    """The Drake proximity shape of a scene shape (a prism symmetric about z = 0)."""
    if isinstance(shape, Disc):
        if height is not None:
            return DrakeCylinder(shape.radius, height)
        return Sphere(shape.radius)
    h = height if height is not None else PRISM_HEIGHT_FACTOR * shape_diameter(shape)
    if isinstance(shape, Box):
        return DrakeBox(shape.size[0], shape.size[1], h)
    v = shape_vertices(shape)
    pts = np.vstack([np.hstack([v, np.full((len(v), 1), -h / 2)]),
                     np.hstack([v, np.full((len(v), 1), h / 2)])]).T
    return Convex(pts, label)


@dc.dataclass(frozen=True)
class GeometryOwner:
    """What a SceneGraph geometry belongs to.

    Attributes:
        kind: ROBOT, OBSTACLE (a movable obstacle), FIXED (a fixed obstacle) or WALL.
        index: robot copy, index into ``scene.obstacles``, or wall number (0..3: -x, +x, -y, +y).
        shape: index of the shape within its owner's geometry list.
    """

    kind: str
    index: int
    shape: int


@dc.dataclass
class Contact:
    """One pair of geometries within the query distance.

    ``a`` and ``b`` are ordered by kind (robot, obstacle, fixed, wall, ghost), then by index: the
    robot is ``a`` when it is in the pair, a movable obstacle is ``a`` against fixed geometry.
    ``normal`` is the unit vector (x, y) along which moving ``b`` away from ``a`` increases their
    distance fastest; ``p_a`` and ``p_b`` are the witness points in the world (x, y).
    ``distance`` is negative for a penetration.
    """

    a: GeometryOwner
    b: GeometryOwner
    distance: float
    normal: np.ndarray
    p_a: np.ndarray
    p_b: np.ndarray


_KIND_ORDER = {ROBOT: 0, OBSTACLE: 1, FIXED: 2, WALL: 3, GHOST: 4}


class World:
    """A Drake Diagram (MultibodyPlant + SceneGraph) holding a scene.

    Args:
        scene: the validated scene.
        robot_copies: number of robot bodies (the planner places one per horizon knot); 0 builds a
            world of obstacles only.
        obstacle_pairs: report obstacle-obstacle and obstacle-fixed pairs (needed to check
            Definition 1 condition 2; the planner needs only robot pairs).
        robot_fixed_pairs: report robot-fixed and robot-wall pairs.
        ghosts: robot poses (n x 3) at which the robot's shapes are welded to the world as
            GHOST geometry (the refinement's fixed copy of the executed path).
        ghost_capsules: when the robot is a single centred disc, weld one capsule per segment
            between consecutive ghost poses instead (the exact swept area of the disc).
        ghost_hulls: weld, per segment between consecutive ghost poses and per robot shape, a
            convex shape that contains everything the shape sweeps over that segment (see
            ``swept_hulls``); the poses are then the path's states, not dense samples.
        obstacles: indices into ``scene.obstacles`` of the obstacles this world holds (default:
            all); owners keep the scene's indices.
        anchored: movable obstacles welded at their original pose instead of being put on joints
            (True: all of them, or a collection of indices), for programs in which nothing moves
            them; they have no entries in q, and pairs among welded geometry are never reported.
        rest_poses: world poses of welded movable obstacles, by index (default: their scene
            poses); ``joint_poses`` gives them where their joints put them.
        builder: add the plant to this builder instead of building a Diagram here (the caller
            then builds it and calls ``attach_context``).
        illustrate: register illustration shapes for drawing (False for worlds that are only
            queried: registering one costs about as much as its proximity shape, and queries
            see proximity geometry only, in the same order).
    """

    def __init__(self, scene: Scene, *, robot_copies: int = 1, obstacle_pairs: bool = True,
                 robot_fixed_pairs: bool = True, ghosts: np.ndarray | None = None,
                 ghost_capsules: bool = False, ghost_hulls: bool = False,
                 obstacles: Iterable[int] | None = None, anchored: bool | Iterable[int] = False,
                 rest_poses: dict[int, RigidTransform] | None = None,
                 builder: DiagramBuilder | None = None, illustrate: bool = True):
        self.scene = scene
        self.illustrated = illustrate
        own_builder = builder is None
        self.builder = builder if builder is not None else DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(self.builder, time_step=0.0)
        self.source_id = self.plant.get_source_id()
        self.owners: dict[GeometryId, GeometryOwner] = {}
        self._ids: dict[tuple[str, int], list[GeometryId]] = {}
        self._hulls: dict[GeometryId, np.ndarray] = {}
        self._inertia = _INERTIA
        n = len(scene.obstacles)
        self.obstacle_indices = list(range(n)) if obstacles is None else sorted(set(obstacles))
        if any(not 0 <= i < n for i in self.obstacle_indices):
            raise ValueError(f"obstacle indices must lie in [0, {n}), got "
                             f"{self.obstacle_indices}")
        welded = set(self.obstacle_indices) if anchored is True else set(anchored or ())
        diameters = [shape_diameter(s) for s in scene.robot.geometry]
        for ob in scene.obstacles:
            diameters += [shape_diameter(s) for s in ob.geometry]
        self.max_diameter = max(diameters) if diameters else 1.0

        self._add_robots(robot_copies)
        self._add_obstacles(welded, rest_poses or {})
        self._add_walls()
        self._add_ghosts(ghosts, capsules=ghost_capsules, hulls=ghost_hulls)
        self.plant.Finalize()
        self._filter_pairs(obstacle_pairs=obstacle_pairs, robot_fixed_pairs=robot_fixed_pairs)
        self._robot_q = np.array([[j.position_start() + m for m in range(3)]
                                  for j in self._robot_joints], dtype=int).reshape(-1, 3)
        self._obstacle_q = {i: [j.position_start() for j in js]
                            for i, js in self._obstacle_joints.items()}
        self.nq = self.plant.num_positions()
        self.q = np.zeros(self.nq)
        self.diagram: Diagram | None = None
        if own_builder:
            diagram = self.builder.Build()
            self.attach_context(diagram, diagram.CreateDefaultContext())

    def _add_robots(self, copies: int) -> None:
        """Robot copies on planar joints."""
        plant, world_body = self.plant, self.plant.world_body()
        self.robot_copies = copies
        self._robot_joints: list[PlanarJoint] = []
        for k in range(copies):
            body = plant.AddRigidBody(f"robot_{k}", self._inertia)
            joint = plant.AddJoint(PlanarJoint(f"robot_{k}_planar", world_body.body_frame(),
                                               body.body_frame()))
            self._robot_joints.append(joint)
            self._register(body, self.scene.robot.geometry, ROBOT, k, ROBOT_RGBA,
                           illustrate=(k == 0))

    def _add_obstacles(self, welded: set[int], rest_poses: dict[int, RigidTransform]) -> None:
        """Obstacles: fixed ones welded to the world at their pose, ``welded`` movable ones at
        ``rest_poses`` or their pose, the others on joints."""
        world_body = self.plant.world_body()
        self._obstacle_joints: dict[int, list] = {}
        self._obstacle_bodies: dict[int, object] = {}
        for i in self.obstacle_indices:
            ob = self.scene.obstacles[i]
            if ob.mode == "fixed":
                self._register(world_body, ob.geometry, FIXED, i, FIXED_RGBA,
                               X_BO=planar_transform(ob.pose), name=ob.name)
            elif i in welded:
                X_WO = rest_poses[i] if i in rest_poses else planar_transform(ob.pose)
                self._register(world_body, ob.geometry, OBSTACLE, i, MOVABLE_RGBA, X_BO=X_WO,
                               name=ob.name)
            else:
                body, self._obstacle_joints[i] = _add_obstacle_joints(self.plant, ob,
                                                                      self._inertia)
                self._obstacle_bodies[i] = body
                self._register(body, ob.geometry, OBSTACLE, i, MOVABLE_RGBA, name=ob.name)

    def _add_walls(self) -> None:
        """The four workspace walls, boxes welded outside the workspace."""
        xmin, xmax, ymin, ymax = self.scene.workspace
        t = WALL_THICKNESS_FACTOR * max(self.max_diameter, 0.1)
        w, h = xmax - xmin, ymax - ymin
        self.walls = [  # centre x, centre y, size x, size y
            (xmin - t / 2, (ymin + ymax) / 2, t, h + 2 * t),
            (xmax + t / 2, (ymin + ymax) / 2, t, h + 2 * t),
            ((xmin + xmax) / 2, ymin - t / 2, w + 2 * t, t),
            ((xmin + xmax) / 2, ymax + t / 2, w + 2 * t, t),
        ]
        for j, (cx, cy, sx, sy) in enumerate(self.walls):
            shape = Box(size=[sx, sy], offset=[cx, cy, 0.0])
            self._register(self.plant.world_body(), [shape], WALL, j, WALL_RGBA,
                           height=PRISM_HEIGHT_FACTOR * 2 * max(self.max_diameter, t))

    def _add_ghosts(self, ghosts, *, capsules: bool, hulls: bool) -> None:
        """Ghosts: the robot's shapes welded along a path; for a robot that is one disc centred
        at its origin, the exact swept shape of each straight segment (a capsule lying in the
        plane); or per segment and shape a convex shape holding its swept area."""
        world_body = self.plant.world_body()
        ghosts = np.zeros((0, 3)) if ghosts is None else np.asarray(ghosts, float)
        self.num_ghosts = len(ghosts)
        geometry = self.scene.robot.geometry
        radius = centred_disc_radius(geometry)
        if (capsules and radius is not None) or (hulls and len(ghosts)):
            if hulls and radius is None:
                for piece in swept_hulls(geometry, ghosts):
                    self._register_swept(world_body, piece)
                return
            for g in range(max(len(ghosts) - 1, 1 if len(ghosts) else 0)):
                # A one-state path is a single disc (a zero-length capsule).
                end = ghosts[min(g + 1, len(ghosts) - 1), :2]
                self._register_capsule(world_body, ghosts[g, :2], end, radius, g)
            return
        for g, pose in enumerate(ghosts):
            self._register(world_body, geometry, GHOST, g, ROBOT_RGBA,
                           X_BO=planar_transform(pose), illustrate=False)

    def attach_context(self, diagram: Diagram, context) -> None:
        """Use ``context`` (a root context of ``diagram``, which holds this world's plant) for
        all queries. Called by the constructor unless a ``builder`` was passed in."""
        self.diagram = diagram
        self.context = context
        self.plant_context = self.plant.GetMyContextFromRoot(context)
        self.sg_context = self.scene_graph.GetMyContextFromRoot(context)
        self.query_object = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        self._push()

    # --------------------------------------------------------------------------------------------
    # Construction helpers
    # --------------------------------------------------------------------------------------------
    def _register(self, body, shapes, kind, index, rgba, *, X_BO=None, name=None, height=None,
                  illustrate=True):
        ids = self._ids.setdefault((kind, index), [])
        for j, shape in enumerate(shapes):
            X_BG = shape_pose(shape)
            if X_BO is not None:
                X_BG = X_BO @ X_BG
            label = f"{kind}_{internal_name(name) if name is not None else index}_g{j}"
            props = ProximityProperties()
            gid = self.plant.RegisterCollisionGeometry(
                body, X_BG, drake_shape(shape, label=label, height=height), label, props)
            self.owners[gid] = GeometryOwner(kind, index, j)
            ids.append(gid)
            if illustrate and self.illustrated:
                vis = drake_shape(shape, label=label + "_vis", height=ILLUSTRATION_HEIGHT)
                self.plant.RegisterVisualGeometry(body, X_BG, vis, label + "_vis",
                                                 np.array([rgba.r(), rgba.g(), rgba.b(), rgba.a()]))

    def _register_capsule(self, body, p0, p1, radius: float, index: int, *,
                          shape: int = 0) -> None:
        d = np.asarray(p1) - np.asarray(p0)
        length = float(np.hypot(d[0], d[1]))
        mid = [(p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2, 0.0]
        label = f"ghost_{index}_{shape}_{len(self.owners)}"
        if length < 1e-9:
            shape, X = Sphere(radius), RigidTransform(mid)
        else:
            # The capsule's axis is its z axis: turn it into the segment's direction.
            yaw = math.atan2(d[1], d[0])
            R = RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeYRotation(math.pi / 2)
            shape, X = Capsule(radius, length), RigidTransform(R, mid)
        gid = self.plant.RegisterCollisionGeometry(body, X, shape, label, ProximityProperties())
        self.owners[gid] = GeometryOwner(GHOST, index, shape)
        self._ids.setdefault((GHOST, index), []).append(gid)

    def _register_swept(self, body, piece: "SweptPiece") -> None:
        """Weld one ``swept_hulls`` piece to ``body`` (the world) as GHOST geometry."""
        if piece.points is None:
            self._register_capsule(body, piece.p0, piece.p1, piece.radius, piece.segment,
                                   shape=piece.shape)
            return
        centre = piece.points.mean(axis=0)
        v = piece.points - centre
        h = PRISM_HEIGHT_FACTOR * point_set_diameter(v)
        pts = np.vstack([np.hstack([v, np.full((len(v), 1), -h / 2)]),
                         np.hstack([v, np.full((len(v), 1), h / 2)])]).T
        label = f"ghost_{piece.segment}_{piece.shape}_{len(self.owners)}"
        gid = self.plant.RegisterCollisionGeometry(
            body, RigidTransform([centre[0], centre[1], 0.0]), Convex(pts, label), label,
            ProximityProperties())
        self.owners[gid] = GeometryOwner(GHOST, piece.segment, piece.shape)
        self._ids.setdefault((GHOST, piece.segment), []).append(gid)

    def _filter_pairs(self, *, obstacle_pairs: bool, robot_fixed_pairs: bool) -> None:
        manager = self.scene_graph.collision_filter_manager()
        robot_ids = [g for (k, _), ids in self._ids.items() if k == ROBOT for g in ids]
        obstacle_ids = [g for (k, _), ids in self._ids.items() if k == OBSTACLE for g in ids]
        static_ids = [g for (k, _), ids in self._ids.items() if k in (FIXED, WALL) for g in ids]
        if robot_ids:
            manager.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(robot_ids)))
        if not obstacle_pairs:
            manager.Apply(CollisionFilterDeclaration().ExcludeWithin(
                GeometrySet(obstacle_ids + static_ids)))
        if not robot_fixed_pairs and robot_ids and static_ids:
            manager.Apply(CollisionFilterDeclaration().ExcludeBetween(
                GeometrySet(robot_ids), GeometrySet(static_ids)))

    # --------------------------------------------------------------------------------------------
    # State
    # --------------------------------------------------------------------------------------------
    def _push(self) -> None:
        self.plant.SetPositions(self.plant_context, self.q)

    def robot_q_indices(self) -> np.ndarray:
        """(robot_copies x 3) indices of each copy's (x, y, theta) in q."""
        return self._robot_q

    def obstacle_q_indices(self, index: int) -> list[int]:
        """Indices in q of obstacle ``index``'s displacement (2 for translate, 1 for rotate,
        3 for planar: dx, dy, dtheta)."""
        return self._obstacle_q[index]

    def hull_vertices(self, gid: GeometryId) -> np.ndarray:
        """The vertices (n x 3, in the geometry's frame) of the hull of convex geometry
        ``gid`` as SceneGraph holds them, in its order: read once per world (reading a hull is
        one call per vertex, and the refinement's planar pieces and the polish's cores both
        ask for it)."""
        found = self._hulls.get(gid)
        if found is None:
            found = convex_vertices(self.query_object.inspector().GetShape(gid))
            self._hulls[gid] = found
        return found

    def geometry_ids(self, kind: str, index: int) -> list[GeometryId]:
        return list(self._ids.get((kind, index), []))

    def set_robot_pose(self, pose: Sequence[float], *, copy: int = 0) -> None:
        """Place robot copy ``copy`` at (x, y, theta)."""
        self.q[self._robot_q[copy]] = pose
        self._push()

    def set_robot_poses(self, poses: np.ndarray) -> None:
        """Place every robot copy: ``poses`` is (robot_copies x 3)."""
        self.q[self._robot_q] = poses
        self._push()

    def _displacement_vector(self, index: int, d) -> tuple[list[int], np.ndarray]:
        idx = self._obstacle_q[index]
        v = np.atleast_1d(np.asarray(d, float)).reshape(-1)
        if len(v) != len(idx):
            mode = self.scene.obstacles[index].mode
            raise ValueError(f"obstacle {self.scene.obstacles[index].name!r} ({mode}) takes a "
                             f"displacement of {len(idx)} entries, got {len(v)}")
        return idx, v

    def set_displacement(self, index: int, d: Sequence[float] | float) -> None:
        """Displace obstacle ``index``: (dx, dy) in meters for translate, (angle,) or an angle
        in radians for rotate, (dx, dy, angle) for planar. A wrong length raises ValueError."""
        idx, v = self._displacement_vector(index, d)
        self.q[idx] = v
        self._push()

    def set_displacements(self, displacements: dict[int, Sequence[float] | float]) -> None:
        """Displace several obstacles at once (missing ones keep their displacement)."""
        for i, d in displacements.items():
            idx, v = self._displacement_vector(i, d)
            self.q[idx] = v
        self._push()

    def reset_displacements(self) -> None:
        for idx in self._obstacle_q.values():
            self.q[idx] = 0.0
        self._push()

    def set_q(self, q: np.ndarray) -> None:
        self.q[:] = q
        self._push()

    # --------------------------------------------------------------------------------------------
    # Queries
    # --------------------------------------------------------------------------------------------
    def signed_distances(self, max_distance: float = 0.0) -> list[Contact]:
        """Every unfiltered pair of geometries closer than ``max_distance`` (penetrations too).

        Pairs between two welded geometries (fixed obstacles, walls) are never reported.
        """
        results = self.query_object.ComputeSignedDistancePairwiseClosestPoints(max_distance)
        inspector = self.query_object.inspector()
        out = []
        for r in results:
            oa, ob = self.owners[r.id_A], self.owners[r.id_B]
            X_WA = self.query_object.GetPoseInWorld(r.id_A)
            X_WB = self.query_object.GetPoseInWorld(r.id_B)
            p_a = (X_WA @ r.p_ACa)[:2]
            p_b = (X_WB @ r.p_BCb)[:2]
            n = -np.asarray(r.nhat_BA_W)[:2]  # from A towards B: pushes B away from A
            if (_KIND_ORDER[oa.kind], oa.index) > (_KIND_ORDER[ob.kind], ob.index):
                oa, ob, p_a, p_b, n = ob, oa, p_b, p_a, -n
            norm = float(np.hypot(n[0], n[1]))
            if norm > 0:
                n = n / norm
            out.append(Contact(oa, ob, float(r.distance), n, p_a, p_b))
        del inspector
        return out

    def pair_distances(self, max_distance: float = 0.0) -> list[tuple]:
        """(owner a, owner b, distance) for every unfiltered pair closer than ``max_distance``,
        ordered as in ``signed_distances``; no witness points (cheaper)."""
        owners = self.owners
        out = []
        for r in self.query_object.ComputeSignedDistancePairwiseClosestPoints(max_distance):
            oa, ob = owners[r.id_A], owners[r.id_B]
            if (_KIND_ORDER[oa.kind], oa.index) > (_KIND_ORDER[ob.kind], ob.index):
                oa, ob = ob, oa
            out.append((oa, ob, r.distance))
        return out

    def robot_contacts(self, max_distance: float = 0.0) -> list[Contact]:
        """Pairs (robot, anything) closer than ``max_distance``."""
        return [c for c in self.signed_distances(max_distance) if c.a.kind == ROBOT]

    def obstacle_contacts(self, max_distance: float = 0.0) -> list[Contact]:
        """Pairs between obstacles, fixed geometry and walls (no robot) closer than max_distance."""
        return [c for c in self.signed_distances(max_distance) if c.a.kind != ROBOT]

    def robot_pose_in_world(self, copy: int = 0) -> np.ndarray:
        return self.q[self._robot_q[copy]].copy()

    def obstacle_pose(self, index: int, displacement=None) -> np.ndarray:
        """World pose (x, y, theta) of obstacle ``index`` under ``displacement`` (default: the
        current one)."""
        ob = self.scene.obstacles[index]
        if ob.mode == "fixed":
            return np.asarray(ob.pose, float)
        d = self.q[self._obstacle_q[index]] if displacement is None else np.atleast_1d(
            np.asarray(displacement, float))
        return displaced_pose(ob, d)


#: When the obstacles near the robot's start are more than this fraction of the movable ones,
#: ``LocalWorlds.worth_it`` says no: one world of the whole scene costs less than rebuilding.
LOCAL_FULL_FRACTION = 0.5


class LocalWorlds:
    """Worlds that hold, of a scene's movable obstacles, only those that a robot near given
    points can touch, rebuilt when the robot leaves them (the planning phase's horizon: one
    World of every obstacle costs O(n^2) in SceneGraph's collision filter, 1.6 GiB and 15 s of
    CPU at 3,000 discs).

    A world built for centres C holds every movable obstacle whose bounding circle (centre o_i
    at its pose origin, radius rho_i = ``geometry_extent``) comes within ``radius`` of some
    centre. A robot whose origin p lies within radius - R of a centre c (R the robot's
    extent) can touch only obstacles with |o_i - p| <= R + rho_i, hence |o_i - c| - rho_i <=
    radius: all of them are in the world (``covers``), and a query there reports exactly the
    pairs a world of the whole scene would.

    Args:
        scene: the scene.
        radius: of the region about each centre (m); larger than the robot's extent.
        make: builds the World holding the obstacles of the given indices.
    """

    def __init__(self, scene: Scene, radius: float, make):
        self.scene, self.radius, self._make = scene, float(radius), make
        self.reach = self.radius - geometry_extent(scene.robot.geometry)
        if not self.reach > 0.0:
            raise ValueError(f"radius {radius} m must exceed the robot's extent")
        self.movable = np.array([i for i, o in enumerate(scene.obstacles) if o.mode != "fixed"],
                                int)
        self._origins = np.array([scene.obstacles[i].pose[:2] for i in self.movable],
                                 float).reshape(-1, 2)
        self._rho = np.array([geometry_extent(scene.obstacles[i].geometry)
                              for i in self.movable], float)
        self.centres = np.zeros((0, 2))
        self.builds = 0

    def near(self, centres: np.ndarray) -> np.ndarray:
        """Indices of the movable obstacles within ``radius`` of some centre (m x 2)."""
        c = np.asarray(centres, float).reshape(-1, 2)
        gap = np.linalg.norm(self._origins[:, None, :] - c[None, :, :], axis=2).min(axis=1)
        return self.movable[gap - self._rho <= self.radius]

    def worth_it(self, start: Sequence[float]) -> bool:
        """Whether a world about ``start`` (x, y) holds at most ``LOCAL_FULL_FRACTION`` of the
        movable obstacles."""
        return len(self.near(np.asarray(start[:2]))) <= LOCAL_FULL_FRACTION * len(self.movable)

    def covers(self, points: np.ndarray) -> bool:
        """Whether the last world built holds everything a robot at ``points`` (m x 2+, robot
        origins) can touch."""
        p = np.asarray(points, float).reshape(len(points), -1)[:, :2]
        if not len(self.centres):
            return False
        d = np.linalg.norm(p[:, None, :] - self.centres[None, :, :], axis=2).min(axis=1)
        return bool(np.all(d <= self.reach))

    def build(self, points: np.ndarray) -> "World":
        """A world for a robot at ``points`` (m x 2+): about the first point when they all lie
        within reach of it (the region then holds the next steps too), else about each."""
        p = np.asarray(points, float).reshape(len(points), -1)[:, :2]
        if np.all(np.linalg.norm(p - p[0], axis=1) <= self.reach):
            p = p[:1]
        self.centres = p.copy()
        self.builds += 1
        return self._make(self.near(p).tolist())


def centred_disc_radius(shapes: Sequence[Shape]) -> float | None:
    """The radius when a body is discs centred at its origin (their union is the largest), else
    None."""
    if all(isinstance(s, Disc) and s.offset[0] == 0 and s.offset[1] == 0 for s in shapes):
        return max(s.radius for s in shapes)
    return None


@dc.dataclass(frozen=True)
class SweptPiece:
    """A convex region of the plane (world frame) holding what one robot shape sweeps over part
    of one path segment: a capsule (disc shapes: axis ``p0``-``p1``, ``radius``) or the convex
    hull of ``points`` (m x 2; box and polygon shapes)."""

    segment: int
    shape: int
    p0: np.ndarray | None = None
    p1: np.ndarray | None = None
    radius: float = 0.0
    points: np.ndarray | None = None


def _local_outline(shape: Shape) -> tuple[np.ndarray, float]:
    """(vertices in the body frame, 0) of a box or polygon; (centre, radius) of a disc."""
    x, y, th = shape.offset
    if isinstance(shape, Disc):
        return np.array([[x, y]], float), float(shape.radius)
    return shape_vertices(shape) @ rotation_2d(th).T + [x, y], 0.0


def swept_hulls(shapes: Sequence[Shape], poses: np.ndarray) -> list[SweptPiece]:
    """Convex regions that together hold everything the robot's ``shapes`` sweep along the path
    through ``poses`` (n x 3), piecewise linear in (x, y, theta) as in ``mdmp_drake.verify``.

    Per segment (split so that no part turns more than ``HULL_MAX_TURN``) and per shape: the
    convex hull of the shape at both ends of the part, grown by the rotation bound
    delta = rho * dtheta^2 / 8, rho the largest distance of a shape point from the robot origin.
    Proof: a shape point v moves as p(s) = c(s) + R(theta(s)) v with c and theta linear in s, so
    e(s) = p(s) - ((1 - s) p(0) + s p(1)) has e(0) = e(1) = 0 and |e''| = dtheta^2 |v|, hence
    |e(s)| <= dtheta^2 |v| s (1 - s) / 2 <= delta; and (1 - s) p(0) + s p(1) lies in the hull of
    the two end shapes. A disc grows its capsule's radius by delta; a polygon's hull takes, at
    every vertex, the corners of a ``HULL_ROUND_SIDES``-gon circumscribing the disc of radius
    delta. A one-state path gives the shapes at that state.
    """
    poses = np.asarray(poses, float).reshape(-1, 3)
    outlines = [_local_outline(sh) for sh in shapes]
    m = HULL_ROUND_SIDES
    ring = np.array([[math.cos(a), math.sin(a)] for a in np.arange(m) * 2 * math.pi / m])
    ring /= math.cos(math.pi / m)
    ends = list(itertools.pairwise(poses)) or [(poses[0], poses[0])]
    out = []
    for k, (a, b) in enumerate(ends):
        parts = max(1, math.ceil(abs(b[2] - a[2]) / HULL_MAX_TURN))
        for t in range(parts):
            x0, x1 = a + (b - a) * (t / parts), a + (b - a) * ((t + 1) / parts)
            turn = abs(x1[2] - x0[2])
            ends_w = [pts @ rotation_2d(x[2]).T + x[:2] for x in (x0, x1) for pts, _ in outlines]
            for j, (pts, r) in enumerate(outlines):
                w0, w1 = ends_w[j], ends_w[len(outlines) + j]
                delta = float(np.hypot(*pts.T).max()) * turn**2 / 8.0
                if r > 0.0:
                    out.append(SweptPiece(k, j, w0[0], w1[0], r + delta))
                    continue
                both = np.vstack([w0, w1])
                if delta > 0.0:
                    both = (both[:, None, :] + delta * ring[None, :, :]).reshape(-1, 2)
                out.append(SweptPiece(k, j, points=both))
    return out


def _add_obstacle_joints(plant: MultibodyPlant, ob: Obstacle, inertia: SpatialInertia):
    """Put movable obstacle ``ob`` on its joints in ``plant``: (its body, its joints in the
    order of its displacement). Prismatic dx and dy along the world axes (translate, planar),
    then a revolute dtheta about z at the pose origin (rotate, planar), the turn applied before
    the shift."""
    X_WO = planar_transform(ob.pose)
    tag = internal_name(ob.name)
    body = plant.AddRigidBody(f"obstacle_{tag}", inertia)
    frame = plant.AddFrame(_fixed_offset_frame(f"origin_{tag}", plant.world_body(), X_WO))
    joints, parent = [], frame
    if ob.mode in TRANSLATING:
        mid = plant.AddRigidBody(f"obstacle_{tag}_x", inertia)
        end = body if ob.mode == "translate" else plant.AddRigidBody(f"obstacle_{tag}_y",
                                                                     inertia)
        # Displacements are world-frame translations: the axes are the world x and y axes
        # expressed in the obstacle's (possibly rotated) original frame.
        joints += [PrismaticJoint(f"{tag}_dx", frame, mid.body_frame(), _world_axis_in(X_WO, 0)),
                   PrismaticJoint(f"{tag}_dy", mid.body_frame(), end.body_frame(),
                                  _world_axis_in(X_WO, 1))]
        parent = end.body_frame()
    if ob.mode in ROTATING:
        joints.append(RevoluteJoint(f"{tag}_dtheta", parent, body.body_frame(),
                                    [0.0, 0.0, 1.0]))
    return body, [plant.AddJoint(j) for j in joints]


def joint_poses(scene: Scene, indices: Iterable[int]) -> dict[int, RigidTransform]:
    """World pose of each movable obstacle of ``indices`` as its joints place it at zero
    displacement.

    That is its scene pose, except that Drake's joint frames for an axis that is not a
    coordinate axis (a translate or planar obstacle turned by theta != 0) add round-off of
    about 1e-16.
    A World that welds obstacles at these poses (``rest_poses``) holds the same geometry as one
    with them on joints, to the last bit. Only the turned obstacles are put on joints, in a
    plant without geometry.
    """
    out = {i: planar_transform(scene.obstacles[i].pose) for i in indices}
    turned = [i for i in out if scene.obstacles[i].pose[2] != 0.0]
    if not turned:
        return out
    plant = MultibodyPlant(time_step=0.0)
    bodies = {i: _add_obstacle_joints(plant, scene.obstacles[i], _INERTIA)[0] for i in turned}
    plant.Finalize()
    context = plant.CreateDefaultContext()
    for i, body in bodies.items():
        out[i] = plant.EvalBodyPoseInWorld(context, body)
    return out


def _fixed_offset_frame(name, body, X_BF):
    from pydrake.multibody.tree import FixedOffsetFrame

    return FixedOffsetFrame(name, body.body_frame(), X_BF)


def _world_axis_in(X_WO: RigidTransform, axis: int) -> list[float]:
    """World axis ``axis`` (0: x, 1: y) expressed in the frame of ``X_WO``."""
    e = np.zeros(3)
    e[axis] = 1.0
    return list(X_WO.rotation().inverse().multiply(e))


def check_scene_geometry(scene: Scene, *, source: str = "<scene>") -> None:
    """Check start and goal against fixed geometry and walls; obstacles inside the workspace.

    Raises:
        SceneError: the robot at the start or goal overlaps fixed geometry or leaves the
            workspace, or an obstacle starts outside the workspace.
    """
    if not scene.robot.geometry:
        return
    # The robot is checked against fixed geometry only, and only obstacles whose bounding
    # circle about their origin reaches the workspace boundary can extend beyond it.
    xmin, xmax, ymin, ymax = scene.workspace
    held = [i for i, ob in enumerate(scene.obstacles) if ob.mode == "fixed"
            or min(ob.pose[0] - xmin, xmax - ob.pose[0], ob.pose[1] - ymin,
                   ymax - ob.pose[1]) <= geometry_extent(ob.geometry)]
    world = World(scene, robot_copies=1, obstacle_pairs=True, robot_fixed_pairs=True,
                  obstacles=held)
    for key in ("start", "goal"):
        world.set_robot_pose(getattr(scene, key))
        for c in world.robot_contacts(0.0):
            if c.b.kind in (FIXED, WALL) and c.distance < -CONTACT_TOL:
                what = (f"fixed obstacle {scene.obstacles[c.b.index].name!r}"
                        if c.b.kind == FIXED else "the workspace boundary")
                raise SceneError(f"the robot there overlaps {what} by {-c.distance:.4g} m",
                                 source=source, field=key)
    xmin, xmax, ymin, ymax = scene.workspace
    for i, ob in enumerate(scene.obstacles):
        if ob.mode == "fixed":
            continue
        x, y = ob.pose[0], ob.pose[1]
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise SceneError(f"obstacle {ob.name!r} lies outside the workspace {scene.workspace}",
                             source=source, field=f"obstacles[{i}].pose")
    for c in world.obstacle_contacts(0.0):
        if c.b.kind == WALL and c.a.kind == OBSTACLE and c.distance < -CONTACT_TOL:
            raise SceneError(
                f"obstacle {scene.obstacles[c.a.index].name!r} extends {-c.distance:.4g} m "
                "outside the workspace", source=source, field=f"obstacles[{c.a.index}].pose")


__all__ = [
    "FIXED",
    "GHOST",
    "OBSTACLE",
    "ROBOT",
    "WALL",
    "Contact",
    "GeometryOwner",
    "LocalWorlds",
    "SceneGraph",
    "SweptPiece",
    "World",
    "check_scene_geometry",
    "convex_vertices",
    "displaced_pose",
    "drake_shape",
    "geometry_extent",
    "internal_name",
    "joint_poses",
    "planar_transform",
    "point_set_diameter",
    "shape_diameter",
    "shape_vertices",
    "swept_hulls",
]
