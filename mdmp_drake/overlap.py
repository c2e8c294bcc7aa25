"""The robot-obstacle overlap metric V of the paper and its penalty, with exact gradients.

For a robot pose x and a movable obstacle o^i, the paper's overlap is

    md = phi(x, o^i)   when phi <= 0,   and 0 otherwise,

with phi the signed distance between the robot's and the obstacle's geometry (paper eq.
collcond, there for spheres: md = ||x' - o|| - (r^r + r^o)). Here phi is SceneGraph's signed
distance on the scene's real shapes. The planning phase penalises sum_i M_i * md_i^2 at every
knot of the horizon; with several shapes per robot or obstacle, every penetrating shape pair
contributes its own md^2 (which equals the paper's term for single shapes and stays C^1). For
an obstacle that can only rotate, md is divided by its lever arm about the pivot, so that the
penalty measures the rotation needed (radians) and steers the robot away from the pivot, where no
rotation clears the way.

The penetrating pairs come from one SceneGraph query for every robot copy at once: the signed-
distance query, or, for a robot of spheres among spheres, boxes and cylinders only, the
penetration query, whose depths and normals for those pairs are the signed distance's to the
last bit (the witness points then follow from the normal as SceneGraph computes them).

SceneGraph's AutoDiff path covers only sphere pairs, so the gradient comes from the witness
points: with n the unit normal from the obstacle towards the robot (``nhat_BA_W`` when the robot
is geometry A) and r the robot's witness point relative to the robot's origin,

    d phi / d(x, y) = n,     d phi / d theta = n . (z x r) = n_y r_x - n_x r_y.
"""

import contextlib

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient
from pydrake.geometry import Box, Cylinder, Sphere

from mdmp_drake.geometry import ROTATING, geometry_extent, rotation_length
from mdmp_drake.scene import Disc, Scene
from mdmp_drake.world import (
    FIXED,
    OBSTACLE,
    ROBOT,
    LocalWorlds,
    World,
    joint_poses,
    shape_pose,
)

#: Smallest lever arm (m) when a rotate obstacle's overlap is turned into a rotation.
MIN_LEVER = 1e-2
#: Distance (m) beyond the workspace corner where robot copies left out of a query are put.
PARK_DISTANCE = 1e3
#: Distance (m) the robot moves before the planner's local overlap world is rebuilt
#: (``local_overlap_worlds``): larger is fewer rebuilds of a larger world.
LOCAL_MARGIN = 1.0


def read_pairs(results) -> np.ndarray:
    """The signed-distance pairs of one SceneGraph query read once into a P x 9 array: distance,
    id_A, id_B (GeometryId values), nhat_BA_W (3), p_ACa (3)."""
    if not results:
        return np.zeros((0, 9))
    values: list[float] = []
    add = values.extend
    for r in results:
        add((r.distance, r.id_A.get_value(), r.id_B.get_value()))
        add(r.nhat_BA_W.tolist())
        add(r.p_ACa.tolist())
    return np.array(values).reshape(-1, 9)


#: The witness point of a pair whose p_ACa ``read_pairs_known`` leaves unread.
_UNREAD = (np.nan, np.nan, np.nan)


def read_pairs_known(results, unknown: list[bool]) -> np.ndarray:
    """``read_pairs`` for a robot of spheres, reading p_ACa only where ``unknown[id_B]`` (the
    other pairs' are NaN): SceneGraph's signed distance of a sphere A to a sphere, box or
    cylinder B gives p_ACa = -radius R_AW nhat_BA_W (``RobotPairs._sphere_witness``), so only
    the pairs with another shape (a convex one, say) need it read."""
    if not results:
        return np.zeros((0, 9))
    values: list[float] = []
    add = values.extend
    for r in results:
        b = r.id_B.get_value()
        add((r.distance, r.id_A.get_value(), b))
        add(r.nhat_BA_W.tolist())
        add(r.p_ACa.tolist() if unknown[b] else _UNREAD)
    return np.array(values).reshape(-1, 9)


def read_penetration(results) -> np.ndarray:
    """The penetrating pairs of one SceneGraph penetration query read once into a P x 6 array:
    signed distance (minus the depth), id_A, id_B (GeometryId values), nhat_BA_W (3)."""
    if not results:
        return np.zeros((0, 6))
    values: list[float] = []
    add = values.extend
    for r in results:
        add((-r.depth, r.id_A.get_value(), r.id_B.get_value()))
        add(r.nhat_BA_W.tolist())
    return np.array(values).reshape(-1, 6)


class RobotPairs:
    """Penetrating (or near) pairs between the robot copies of a World and its other geometry,
    as arrays with the robot's witness points, for gradients d phi / d pose.

    Args:
        scene: the scene (the robot's shapes).
        world: a World whose robot geometries are registered before everything else, so that
            SceneGraph makes the robot geometry A of every pair (it orders pairs by id).
        other_kinds: the owner kinds of the geometry paired with the robot.
        indices: of those owners, only these (None: all).
        local: rebuild the world from these ``LocalWorlds`` whenever the robot copies of a
            query leave what it holds (``world`` is then its first one).
    """

    def __init__(self, scene: Scene, world: World, other_kinds: tuple[str, ...],
                 indices=None, *, local: LocalWorlds | None = None):
        self.scene, self.local = scene, local
        self._kinds, self._indices = other_kinds, indices
        xmax, ymax = scene.workspace[1], scene.workspace[3]
        #: Where copies left out of a query are put: far from everything.
        self.park = np.array([xmax + PARK_DISTANCE, ymax + PARK_DISTANCE, 0.0])
        #: How many queries ``pairs`` has made (a result kept from before the last one is
        #: no longer the world's state).
        self.queries = 0
        self._attach(world)

    def _attach(self, world: World) -> None:
        """Query ``world`` from now on: its geometry ids read into lookup arrays."""
        scene, other_kinds, indices = self.scene, self._kinds, self._indices
        self.world = world
        size = max(g.get_value() for g in world.owners) + 1
        self._geo = np.full(size, -1, int)  # robot geometry id -> row of the arrays below
        copies, rotations, offsets, discs, others = [], [], [], [], {}
        shapes = []
        for gid, owner in world.owners.items():
            if owner.kind == ROBOT:
                X_BG = shape_pose(scene.robot.geometry[owner.shape])
                self._geo[gid.get_value()] = len(copies)
                copies.append(owner.index)
                shapes.append(owner.shape)
                rotations.append(X_BG.rotation().matrix()[:2, :2])
                offsets.append(X_BG.translation()[:2])
                discs.append(isinstance(scene.robot.geometry[owner.shape], Disc))
            elif owner.kind in other_kinds and (indices is None or owner.index in indices):
                others[gid.get_value()] = (owner.index, owner.shape)
        robot_ids = [g.get_value() for g, o in world.owners.items() if o.kind == ROBOT]
        other_ids = [g.get_value() for g, o in world.owners.items() if o.kind in other_kinds]
        if robot_ids and other_ids and max(robot_ids) > min(other_ids):
            raise ValueError("the world must register the robot before the other geometry")
        self._geo_copy = np.array(copies, int)
        self._geo_shape = np.array(shapes, int)
        # (copy, shape) -> robot geometry row
        self._geo_row = np.full((max(copies, default=-1) + 1, max(shapes, default=-1) + 1), -1)
        self._geo_row[self._geo_copy, self._geo_shape] = np.arange(len(copies))
        #: The last full query's (poses, pairs' rows, geometry rows, ranks, its mode, the
        #: obstacles' q, each copy's pose bytes -> the copy), for ``_reused``.
        self._kept: tuple | None = None
        self._geo_R = np.array(rotations).reshape(-1, 2, 2)
        self._geo_p = np.array(offsets).reshape(-1, 2)
        self._geo_disc = np.array(discs, bool)
        # The rank of each paired geometry's (owner index, shape) among all of them (equal for
        # equal pairs), and sort keys of a pair's two geometry ids: key_A[id_A] + key_B[id_B] is
        # robot geometry row * ranks + rank for a robot-other pair, at least ``_unpaired`` for
        # any other pair.
        keys = sorted(set(others.values()))
        ranks = max(len(keys), 1)
        self._unpaired = 4 * ranks * (len(copies) + 1)
        self._key_A = np.full(size, self._unpaired, int)
        self._key_A[self._geo >= 0] = self._geo[self._geo >= 0] * ranks
        self._key_B = np.full(size, self._unpaired, int)
        rank = {key: j for j, key in enumerate(keys)}
        for gid, key in others.items():
            self._key_B[gid] = rank[key]
        self._ranks = ranks
        self._rank_owner = np.array([k[0] for k in keys] or [-1], int)
        #: Every robot shape at the robot's origin, unrotated (a centred disc, say).
        self._plain = bool(np.all(self._geo_R == np.eye(2)) and not np.any(self._geo_p))
        self._spheres, self._unknown = self._sphere_radii(world, size)
        self._radius = self._spheres if not any(self._unknown) else None

    def _sphere_radii(self, world: World, size: int) -> tuple[np.ndarray | None, list[bool]]:
        """The robot geometries' sphere radii for a robot of spheres at its origin (else None),
        and which of the other geometry ids (a list over id values) have a shape other than a
        sphere, box or cylinder. SceneGraph's signed distance of a sphere to those three is the
        distance of its centre less its radius, with the witness point on the sphere from the
        normal (``_sphere_witness``); with no other shape at all (``_radius``), its penetration
        query gives every penetrating pair as the signed-distance query does, to the last bit,
        for less (a little less to compute, and no witness points to read). Convex shapes and
        boxes on the robot go through other algorithms, with other witness points."""
        unknown = [False] * size
        if not self._plain:
            return None, unknown
        shape = world.query_object.inspector().GetShape
        radius = np.zeros(len(self._geo_copy))
        for gid, owner in world.owners.items():
            s = shape(gid)
            if owner.kind == ROBOT and isinstance(s, Sphere):
                radius[self._geo[gid.get_value()]] = s.radius()
            elif owner.kind == ROBOT:
                return None, [False] * size
            elif not isinstance(s, Sphere | Box | Cylinder):
                unknown[gid.get_value()] = True
        return radius, unknown

    def pairs(self, poses: np.ndarray, max_distance: float = 0.0, only=None):
        """Pairs closer than ``max_distance`` for robot copies at ``poses`` (K x 3); with
        ``only`` (copy indices), for those copies alone (the others are parked far away).

        Returns:
            (copy, other, phi, n, r, arm): arrays over pairs; other the owner index of the
            paired geometry, n (P x 2) the unit normal from it towards the robot, r (P x 2) the
            robot witness point relative to the robot origin in world axes, arm (P x 2) the point
            about which the robot's contact turns: a disc's centre (its contact point is not
            fixed to the body), else the witness point itself (a vertex).
        """
        penetration = max_distance <= 0.0 and self._radius is not None
        known = not penetration and self._spheres is not None
        found = self._reused(poses, (max_distance, penetration, known)) if only is None else None
        rows, geo, rank = found if found is not None else self._query(
            poses, max_distance, only, penetration, known)
        other = self._rank_owner[rank]
        copies = self._geo_copy[geo]
        th = poses[copies, 2]
        c, s = np.cos(th), np.sin(th)
        p = self._sphere_witness(c, s, geo, rows[:, 3:6]) if penetration else rows[:, 6:8]
        if known:
            unread = np.isnan(p[:, 0])
            if unread.any():
                p = p.copy()
                p[unread] = self._sphere_witness(c[unread], s[unread], geo[unread],
                                                 rows[unread, 3:6])
        r, arm = self._witness(c, s, geo, p)
        n = rows[:, 3:5]
        norm = np.sqrt(n[:, 0] * n[:, 0] + n[:, 1] * n[:, 1])[:, None]
        n = n / np.where(norm > 0, norm, 1.0)
        return copies, other, rows[:, 0], n, r, arm

    def _query(self, poses: np.ndarray, max_distance: float, only, penetration: bool,
               known: bool):
        """One SceneGraph query for the copies at ``poses`` (those ``only``): its rows in
        ``_ordered``'s order, with their robot geometry rows and ranks. A full query is kept
        for ``_reused``."""
        self.queries += 1
        shown = poses if only is None else poses[only]
        if self.local is not None and not self.local.covers(shown):
            self._attach(self.local.build(shown))
        world = self.world
        if only is None:
            world.set_robot_poses(poses)
        else:
            placed = np.tile(self.park, (len(poses), 1))
            placed[only] = poses[only]
            world.set_robot_poses(placed)
        query = world.query_object
        if penetration:
            rows = read_penetration(query.ComputePointPairPenetration())
        else:
            results = query.ComputeSignedDistancePairwiseClosestPoints(max_distance)
            rows = read_pairs_known(results, self._unknown) if known else read_pairs(results)
        rows, geo, rank = self._ordered(rows, max_distance)
        self._kept = None if only is not None else (
            poses.copy(), rows, geo, rank, (max_distance, penetration, known), self._obstacle_q(),
            {row.tobytes(): j for j, row in enumerate(np.ascontiguousarray(poses, float))})
        return rows, geo, rank

    def _ordered(self, rows: np.ndarray, max_distance: float):
        """A query's rows of the robot-other pairs closer than ``max_distance``, in one order,
        with their robot geometry rows and the other geometry's ranks."""
        ids = rows[:, 1:3].astype(int)
        key = self._key_A[ids[:, 0]] + self._key_B[ids[:, 1]]
        if max_distance <= 0.0:
            key[rows[:, 0] >= 0.0] = self._unpaired
        # One order whatever SceneGraph's: by robot geometry (copy, shape), then the other
        # owner's index and shape, so that sums over the pairs do not depend on which other
        # geometry the world holds, how it is attached, or the ids it was given (a stable
        # sort: the pairs left out go last).
        order = np.argsort(key, kind="stable")
        order = order[:np.count_nonzero(key < self._unpaired)]
        rows, geo, rank = rows[order], *np.divmod(key[order], self._ranks)
        return rows, geo, rank

    def _obstacle_q(self) -> np.ndarray:
        """The world's positions other than the robot copies' (the obstacles' joints)."""
        q = self.world.q
        keep = np.ones(len(q), bool)
        keep[self.world.robot_q_indices().reshape(-1)] = False
        return q[keep]

    def _reused(self, poses: np.ndarray, mode: tuple):
        """The rows of a query at ``poses`` from the last full query, when every copy's pose
        is one of its copies' poses to the last bit (the shifted warm start of a step: its
        knots are the last plan's), in the same world with the obstacles where they were and
        the same ``mode`` (max_distance, and how the rows were read); else None. A pair's
        SceneGraph numbers depend on its two shapes and their poses alone, not on the other
        copies or on which copy it is, so these are the rows such a query gives, bit for bit
        (then put in ``_ordered``'s order)."""
        kept = self._kept
        if kept is None or kept[4] != mode or len(poses) != len(kept[0]):
            return None
        source, src = kept[6], []
        for row in np.ascontiguousarray(poses, float):  # stops at the first pose not kept
            j = source.get(row.tobytes())
            if j is None:
                return None
            src.append(j)
        if not np.array_equal(kept[5], self._obstacle_q()):
            return None
        rows, geo, rank = kept[1:4]
        old_copy = self._geo_copy[geo]
        picked = [np.flatnonzero(old_copy == j) for j in src]
        idx = np.concatenate(picked)
        new_copy = np.repeat(np.arange(len(src)), [len(sel) for sel in picked])
        new_geo = self._geo_row[new_copy, self._geo_shape[geo[idx]]]
        order = np.argsort(new_geo * self._ranks + rank[idx], kind="stable")
        return rows[idx][order], new_geo[order], rank[idx][order]

    def _sphere_witness(self, c: np.ndarray, s: np.ndarray, geo: np.ndarray, nhat: np.ndarray
                        ) -> np.ndarray:
        """The witness points on the robot spheres (P x 2, in their frames) that the signed-
        distance query reports: -radius R_AW nhat_BA_W for a sphere A at headings (c, s) =
        (cos, sin), with SceneGraph's own arithmetic (R_AW's three products summed in order)."""
        radius = -self._spheres[geo]
        p = np.empty((len(geo), 2))
        p[:, 0] = radius * (c * nhat[:, 0] + s * nhat[:, 1] + 0.0 * nhat[:, 2])
        p[:, 1] = radius * (-s * nhat[:, 0] + c * nhat[:, 1] + 0.0 * nhat[:, 2])
        return p

    def _witness(self, c: np.ndarray, s: np.ndarray, geo: np.ndarray, p: np.ndarray):
        """The robot witness points p (P x 2, in their shapes' frames) relative to the robot
        origin in world axes, for robot headings (c, s) = (cos, sin), and the points the
        contacts turn about (``pairs``' r and arm)."""
        # Witness point in the robot body frame, then rotated into world axes.
        w = p if self._plain else (
            np.einsum("pij,pj->pi", self._geo_R[geo], p) + self._geo_p[geo])
        r = np.empty((len(c), 2))
        r[:, 0] = c * w[:, 0] - s * w[:, 1]
        r[:, 1] = s * w[:, 0] + c * w[:, 1]
        if self._plain:  # every shape at the robot origin: a disc's centre is the origin
            return r, np.where(self._geo_disc[geo][:, None], 0.0, r)
        po = self._geo_p[geo]
        centre = np.stack([c * po[:, 0] - s * po[:, 1], s * po[:, 0] + c * po[:, 1]], axis=1)
        return r, np.where(self._geo_disc[geo][:, None], centre, r)


def pose_gradient(n: np.ndarray, r: np.ndarray) -> np.ndarray:
    """d phi / d (x, y, theta) per pair (P x 3): n in the plane, n . (z x r) for the heading."""
    g = np.empty((len(n), 3))
    g[:, :2] = n
    g[:, 2] = n[:, 1] * r[:, 0] - n[:, 0] * r[:, 1]
    return g


def overlap_world(scene: Scene, robot_copies: int, obstacles=None) -> World:
    """The world of the overlap penalty: ``robot_copies`` robot copies and the obstacles at
    their poses, welded (the planning phase does not move them; a plant with every obstacle on
    its joints recomputes all their poses whenever a robot copy moves: 1.4 ms a query at 1,000
    obstacles against 0.03 ms welded): ``World(anchored=True)``, with robot-fixed and
    obstacle-obstacle pairs filtered, so a query reports only robot-movable pairs. They are
    welded where their joints put them (``joint_poses``), so the penalty is the one of a world
    with every obstacle on its joints to the last bit, and so are the planner's plans.
    ``obstacles``: the indices of those it holds (default: all)."""
    held = range(len(scene.obstacles)) if obstacles is None else obstacles
    movable = [i for i in held if scene.obstacles[i].mode != "fixed"]
    return World(scene, robot_copies=robot_copies, obstacle_pairs=False, robot_fixed_pairs=False,
                 obstacles=obstacles, anchored=True, rest_poses=joint_poses(scene, movable),
                 illustrate=False)


def local_overlap_worlds(scene: Scene, robot_copies: int, reach: float) -> LocalWorlds | None:
    """``LocalWorlds`` of ``overlap_world``s for robot copies that stay within ``reach`` (m) of
    the first one (the horizon's knots), rebuilt after the robot has moved ``LOCAL_MARGIN``;
    None when a world about the start would hold most of the scene anyway."""
    radius = reach + LOCAL_MARGIN + geometry_extent(scene.robot.geometry)
    local = LocalWorlds(scene, radius, lambda near: overlap_world(scene, robot_copies, near))
    return local if local.worth_it(scene.start) else None


class OverlapPenalty:
    """sum over robot copies k and penetrating pairs (k, i) of M_i * phi^2, with its gradient.

    The world holds one robot copy per penalised knot (``robot_copies``), with robot-robot,
    obstacle-obstacle and robot-fixed pairs filtered out, so one SceneGraph query evaluates every
    knot of the horizon at once. The penalty is a sum of squared residuals (``residuals``), which
    a Gauss-Newton step uses directly.

    Args:
        scene: the scene (gives M_i per obstacle).
        world: ``overlap_world(scene, K)``, or a World built with ``obstacle_pairs=False,
            robot_fixed_pairs=False``.
        scale: a multiplier on every M_i (the planner lowers it when the robot stalls).
        local: ``local_overlap_worlds``; ``world`` (its first, ``local.build``) is then rebuilt
            from it as the robot moves (the penalty is the one on a world of every obstacle,
            bit for bit).
    """

    def __init__(self, scene: Scene, world: World, *, scale: float = 1.0,
                 local: LocalWorlds | None = None):
        self.scene = scene
        self.scale = scale
        self.evaluations = 0
        #: Whether the AutoDiffXd poses handed to ``__call__`` carry the unit seed: each pose
        #: entry's gradient the unit vector of its own position, as Drake's SNOPT (without
        #: variable scaling) and IPOPT interfaces seed a binding's variables. The cost's
        #: gradient is then returned as it is, without the chain rule through the seed
        #: (``grad @ I``, the same numbers: ``grad`` holds no -0.0, it is summed onto zeros).
        #: ``RecedingHorizonProgram.solve`` sets it around its own solves (``unit_seeded``).
        self.unit_seed = False
        #: The last ``value_and_gradient``: (key, queries, world and its q then, value,
        #: gradient).
        self._last: tuple | None = None
        self.knots = world.robot_copies
        # The movable obstacles, on joints (OBSTACLE) or welded (``overlap_world``).
        movable = {i for i, o in enumerate(scene.obstacles) if o.mode != "fixed"}
        #: The robot copies' pairs with the movable obstacles (also the executed path's
        #: overlap samples, ``path.path_overlaps``).
        self.robot_pairs = RobotPairs(scene, world, (OBSTACLE, FIXED), movable, local=local)
        self._M = np.array([scene.overlap_weight(o) for o in scene.obstacles] or [0.0])
        # Overlaps measured through the lever: rotate (md / lever, rad) and planar (md / max(
        # lever / rho, 1), m: the cheaper first-order clearing, ``mdmp_drake.path._push``).
        self._rotate = np.array([o.mode in ROTATING for o in scene.obstacles] or [False])
        self._any_rotate = bool(self._rotate.any())
        self._rho = np.array([rotation_length(o) if o.mode == "planar" else 0.0
                              for o in scene.obstacles] or [0.0])
        self._pivot = np.array([o.pose[:2] for o in scene.obstacles] or [[0.0, 0.0]], float)

    @property
    def world(self) -> World:
        """The world queried last (with ``local``, the one holding the obstacles near it)."""
        return self.robot_pairs.world

    # --------------------------------------------------------------------------------------------
    def pairs(self, poses: np.ndarray, only=None):
        """Penetrating pairs for robot copies at ``poses`` (K x 3) (or the copies ``only``).

        Returns:
            (copy, obstacle, phi, n, r): arrays over pairs; n (P x 2) the unit normal from the
            obstacle towards the robot, r (P x 2) the robot witness point relative to the robot
            origin, in world axes.
        """
        copies, obstacles, phis, n, r, self._arm = self.robot_pairs.pairs(poses, only=only)
        return copies, obstacles, phis, n, r

    def _lever(self, poses: np.ndarray, k, i, phi, n, r):
        """A rotate obstacle's overlap is measured as the rotation that clears it to first
        order, md / lever (radians, like its displacement); a planar one's as the cheaper of
        a shift and a turn, md / max(lever / rho, 1) (meters). The lever l = n . (z x a), a the
        obstacle witness point about the pivot, changes as the robot slides along the obstacle's
        face (the witness point follows it tangentially): dl/dp = sign(l) t with t = (n_y, -n_x).
        This steers the robot away from the pivot, where no rotation clears the way.

        Returns:
            (lever, d lever / d pose) per pair.
        """
        p_b = poses[k, :2] + r - phi[:, None] * n
        arm = p_b - self._pivot[i]
        lever_signed = n[:, 1] * arm[:, 0] - n[:, 0] * arm[:, 1]
        lever = np.maximum(np.abs(lever_signed), MIN_LEVER)
        t = np.sign(lever_signed)[:, None] * np.stack([n[:, 1], -n[:, 0]], axis=1)
        t = np.where((np.abs(lever_signed) > MIN_LEVER)[:, None], t, 0.0)
        rho = self._rho[i]
        planar = rho > 0
        if np.any(planar):  # lever / rho where a turn clears for less than a shift, else 1
            safe = np.where(planar, rho, 1.0)
            ratio = np.abs(lever_signed) / safe
            t = t * np.where(planar, np.where(ratio > 1.0, 1.0 / safe, 0.0), 1.0)[:, None]
            lever = np.where(planar, np.maximum(ratio, 1.0), lever)
        return lever, pose_gradient(t, self._arm)

    def residuals(self, poses: np.ndarray, only=None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The penalty as sum_p rho_p^2 over penetrating pairs, from one SceneGraph query (of
        the robot copies ``only``, when given).

        Returns:
            (copy, rho, jac): the robot copy of each pair, its residual sqrt(M_i) md (md / lever
            for a rotate obstacle) and d rho / d (x, y, theta) of that copy (P x 3).
        """
        self.evaluations += 1
        k, i, phi, n, r = self.pairs(poses, only)
        sqrt_m = np.sqrt(self.scale * self._M[i])
        g_phi = pose_gradient(n, r)
        rho = sqrt_m * phi
        jac = sqrt_m[:, None] * g_phi
        rot = self._rotate[i] if self._any_rotate else None
        if rot is not None and rot.any():
            lever, g_lever = self._lever(poses, k, i, phi, n, r)
            jac_rot = sqrt_m[:, None] * (g_phi / lever[:, None]
                                         - (phi / lever**2)[:, None] * g_lever)
            rho = np.where(rot, rho / lever, rho)
            jac = np.where(rot[:, None], jac_rot, jac)
        return k, rho, jac

    def value_and_gradient(self, poses: np.ndarray) -> tuple[float, np.ndarray]:
        """Penalty and its gradient with respect to ``poses`` flattened (K * 3).

        The last result is kept: a call at the very same poses and scale, the world unchanged
        and not queried since (SNOPT evaluates about one point a step twice), returns it
        without a query (the same numbers: the penalty is a function of the poses, the scale
        and the world's state)."""
        self.evaluations += 1
        rp = self.robot_pairs
        key = (self.scale, poses.shape, np.ascontiguousarray(poses, float).tobytes())
        last = self._last
        if (last is not None and last[0] == key and last[1] == rp.queries
                and last[2] is rp.world and np.array_equal(last[3], rp.world.q)):
            return last[4], last[5].copy()
        value, grad = self._value_and_gradient(poses)
        self._last = (key, rp.queries, rp.world, rp.world.q.copy(), value, grad.copy())
        return value, grad

    def _value_and_gradient(self, poses: np.ndarray) -> tuple[float, np.ndarray]:
        """``value_and_gradient`` from the pairs of one query."""
        k, i, phi, n, r = self.pairs(poses)
        grad = np.zeros(poses.shape)
        if len(k) == 0:
            return 0.0, grad.reshape(-1)
        m = self.scale * self._M[i]
        value_terms = m * phi * phi
        g_phi = pose_gradient(n, r)
        g = (2.0 * m * phi)[:, None] * g_phi
        rot = self._rotate[i]
        if np.any(rot):
            lever, g_lever = self._lever(poses, k, i, phi, n, r)
            g_rot = (2.0 * m * phi / lever**2)[:, None] * g_phi - (
                2.0 * m * phi * phi / lever**3)[:, None] * g_lever
            value_terms = np.where(rot, value_terms / lever**2, value_terms)
            g = np.where(rot[:, None], g_rot, g)
        value = float(np.sum(value_terms))
        for j in range(3):
            np.add.at(grad[:, j], k, g[:, j])
        return value, grad.reshape(-1)

    def __call__(self, z):
        """MathematicalProgram cost over the flattened knot poses (float or AutoDiffXd)."""
        if z.dtype == object:
            z = z.reshape(-1)
            poses = np.fromiter(map(AutoDiffXd.value, z), float, len(z)).reshape(-1, 3)
            value, grad = self.value_and_gradient(poses)
            return AutoDiffXd(value, grad if self.unit_seed else grad @ ExtractGradient(z))
        return self.value_and_gradient(np.asarray(z, float).reshape(-1, 3))[0]

    @contextlib.contextmanager
    def unit_seeded(self, on: bool = True):
        """``unit_seed`` set to ``on`` within the block (restored after it)."""
        before, self.unit_seed = self.unit_seed, on
        try:
            yield self
        finally:
            self.unit_seed = before
