"""The displacement polish's pair clearances as one vectorised constraint per round.

Each pair is a geometry of a free obstacle and another geometry of the refinement's world (a
ghost of the path, another obstacle, fixed geometry or a wall). Its signed distance is the exact
planar one of ``mdmp_drake.plane_gradients``, evaluated for every pair of the constraint in one
batch, with its gradient with respect to the free obstacles' displacements only (the polish's
decision variables). Everything that is not a free obstacle stands still during a polish: it is
read once from the world's SceneGraph (its shape and world pose) and placed in the plane.

How a shape lies in the plane (every shape of the world is a prism or sphere symmetric about
z = 0, ``mdmp_drake.world``): a ``Sphere`` is a disc (a point core grown by its radius), a
``Capsule`` lying in the plane a segment grown by its radius, a ``Box`` its rectangle, a
``Convex`` prism the convex hull of its vertices' (x, y). A free obstacle's shapes come from the
scene in its body frame and move with its displaced pose (``mdmp_drake.geometry.displaced_pose``:
the shift (dx, dy) of its origin and the turn dtheta about that origin).
"""

import weakref

import numpy as np
import shapely
from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Capsule, Convex, Sphere

from mdmp_drake.geometry import displacement_parts, rotation_2d, shape_vertices
from mdmp_drake.plane_gradients import Pieces, signed_distances
from mdmp_drake.polish_program import autodiff_eval
from mdmp_drake.scene import Disc, Scene, Shape
from mdmp_drake.world import FIXED, GHOST, OBSTACLE, WALL, World, convex_vertices

#: Core = (vertices (n, 2), radius): see ``mdmp_drake.plane_gradients``.
Core = tuple[np.ndarray, float]


def shape_core(shape: Shape) -> Core:
    """A scene shape's core in its body frame (its offset applied)."""
    x, y, th = shape.offset
    if isinstance(shape, Disc):
        return np.array([[x, y]], float), float(shape.radius)
    return shape_vertices(shape) @ rotation_2d(th).T + [x, y], 0.0


def drake_core(shape, X_WG, hull: np.ndarray | None = None) -> Core:
    """A Drake proximity shape at world pose ``X_WG`` as a core in the world's plane
    (``hull``: a ``Convex`` shape's hull vertices when already read, ``World.hull_vertices``)."""
    p, R = X_WG.translation(), X_WG.rotation().matrix()
    if isinstance(shape, Sphere):
        return p[None, :2].copy(), shape.radius()
    if isinstance(shape, Capsule):
        half = shape.length() / 2 * R[:, 2]
        return np.array([(p - half)[:2], (p + half)[:2]]), shape.radius()
    if isinstance(shape, DrakeBox):
        a, b = shape.width() / 2, shape.depth() / 2
        local = np.array([[-a, -b, 0.0], [a, -b, 0.0], [a, b, 0.0], [-a, b, 0.0]])
        return (local @ R.T + p)[:, :2], 0.0
    if isinstance(shape, Convex):
        local = convex_vertices(shape) if hull is None else hull
        ring = shapely.MultiPoint((local @ R.T + p)[:, :2]).convex_hull
        ring = shapely.geometry.polygon.orient(ring, 1.0)
        return np.asarray(ring.exterior.coords)[:-1], 0.0
    raise TypeError(f"no planar form for {type(shape).__name__}")


#: Cores of a world's geometry welded to the world (ghosts, fixed geometry, walls), by world and
#: geometry id: they never move, and every polish round on the world asks for them again.
_WELDED_CORES: "weakref.WeakKeyDictionary[World, dict]" = weakref.WeakKeyDictionary()


def _other_core(world: World, gid, kind: str) -> Core:
    """``drake_core`` of a geometry that is not a free obstacle's at its current world pose;
    kept per world for the welded kinds."""
    welded = kind in (GHOST, FIXED, WALL)
    cache = _WELDED_CORES.setdefault(world, {}) if welded else {}
    core = cache.get(gid)
    if core is None:
        qo = world.query_object
        shape = qo.inspector().GetShape(gid)
        core = drake_core(shape, qo.GetPoseInWorld(gid),
                          world.hull_vertices(gid) if isinstance(shape, Convex) else None)
        if welded:
            cache[gid] = core
    return core


class PairClearance:
    """Signed distances of geometry pairs of a frozen refinement world, with their Jacobian
    with respect to the free obstacles' displacements.

    Args:
        world: the refinement's world, at the configuration every non-free obstacle keeps.
        free: indices of the free obstacles, in the order of their variables.
        pairs: (geometry of a free obstacle, other geometry) GeometryId pairs.
    """

    def __init__(self, world: World, free: list[int], pairs: list[tuple]):
        scene: Scene = world.scene
        self.free = list(free)
        body = {i: f for f, i in enumerate(self.free)}
        sizes = [len(world.obstacle_q_indices(i)) for i in self.free]
        self.nx = int(sum(sizes))
        starts = np.cumsum([0, *sizes])
        # pose of free body f = base[f] + lift[f] @ x
        self.base = np.array([scene.obstacles[i].pose for i in self.free], float).reshape(-1, 3)
        self.lift = np.zeros((len(self.free), 3, self.nx))
        for f, i in enumerate(self.free):
            shift, turn = displacement_parts(scene.obstacles[i].mode, np.arange(sizes[f]))
            for axis, k in [*zip((0, 1), shift, strict=False), *((2, t) for t in turn)]:
                self.lift[f, axis, starts[f] + int(k)] = 1.0
        rows: dict = {}
        cores: list[Core] = []
        owner_body: list[int] = []

        def row(gid) -> int:
            if gid not in rows:
                owner = world.owners[gid]
                if owner.kind == OBSTACLE and owner.index in body:
                    shape = scene.obstacles[owner.index].geometry[owner.shape]
                    cores.append(shape_core(shape))
                    owner_body.append(body[owner.index])
                else:
                    cores.append(_other_core(world, gid, owner.kind))
                    owner_body.append(-1)
                rows[gid] = len(cores) - 1
            return rows[gid]

        self.a_rows = np.array([row(a) for a, _ in pairs], int)
        self.b_rows = np.array([row(b) for _, b in pairs], int)
        self.table = Pieces.stack(cores)
        self.body = np.array(owner_body, int)
        if (self.body[self.a_rows] < 0).any():
            raise ValueError("every pair's first geometry must belong to a free obstacle")
        self._moving = np.flatnonzero(self.body >= 0)
        # Each side cut to its widest core (a padded core's first n vertices are the core).
        self._widths = (int(self.table.count[self.a_rows].max(initial=1)),
                        int(self.table.count[self.b_rows].max(initial=1)))

    def sparsity(self) -> list[tuple[int, int]]:
        """(pair, variable) of every entry of the Jacobian that can be non-zero: each pair
        depends on the displacements of its one or two free obstacles only."""
        uses = self.lift.any(axis=1)  # (free, nx): the variables of each free obstacle
        fa, fb = self.body[self.a_rows], self.body[self.b_rows]
        depends = uses[fa] | (uses[np.maximum(fb, 0)] & (fb >= 0)[:, None])
        return [(int(k), int(c)) for k, c in zip(*np.nonzero(depends), strict=True)]

    def __len__(self) -> int:
        return len(self.a_rows)

    def poses(self, x: np.ndarray) -> np.ndarray:
        """(free, 3) world poses of the free obstacles at displacements ``x``."""
        return self.base + self.lift @ np.asarray(x, float)

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed distances (pairs,), Jacobian (pairs, nx)) at displacements ``x``."""
        poses = self.poses(x)
        vertices = self.table.vertices.copy()
        vertices[self._moving] = self.table.take(self._moving).placed(
            poses[self.body[self._moving]]).vertices
        count, radius = self.table.count, self.table.radius
        (ra, rb), (wa, wb) = (self.a_rows, self.b_rows), self._widths
        res = signed_distances(Pieces(vertices[ra, :wa], count[ra], radius[ra]),
                               Pieces(vertices[rb, :wb], count[rb], radius[rb]))
        fa, fb = self.body[self.a_rows], self.body[self.b_rows]
        jac = np.einsum("kc,kcn->kn", res.gradient_a(poses[fa, :2]), self.lift[fa])
        both = np.flatnonzero(fb >= 0)
        if len(both):
            grad_b = res.gradient_b(poses[np.maximum(fb, 0), :2])
            jac[both] += np.einsum("kc,kcn->kn", grad_b[both], self.lift[fb[both]])
        return res.distance, jac

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The distances at ``x``: floats, or AutoDiffXd carrying the Jacobian (the form a
        MathematicalProgram's generic constraint is evaluated in)."""
        return autodiff_eval(self.evaluate, x)


__all__ = ["Core", "PairClearance", "drake_core", "shape_core"]
