"""Sample-Displacement's candidate checks in the plane, every candidate of an increment at once.

The refinement's world holds spheres (disc obstacles), prisms (boxes and polygons, the walls,
swept hulls) and capsules lying in the plane (a disc robot's ghosts), all symmetric about the
plane z = 0 and tall enough that their closest points lie in it: each pair's signed distance is
that of their sections, convex pieces in the plane. Here every piece is a disc (a point grown
by a radius), a convex polygon, or a segment grown by a radius (a capsule), and a pair's signed
distance is computed exactly: for convex A and B, sd(A + D_r, B + D_s) = sd(A, B) - r - s (D_r
the disc of radius r about the origin), apart and in penetration alike, with sd of polygons
and segments by ``mdmp_drake.plane_distances``. A segment has no interior, so a disc's distance
to it is the distance to the segment itself.

A candidate only asks whether each pair comes closer than its need, and by how much: a polygon
pair is measured in stages, each only where the one before leaves it near (the separating-axis
gap along the own piece's normals, then along the other's, then the exact distance), the gap
being a lower bound on the distance; a pair it clears by ``CLEAR_SLACK`` counts nothing either
way, so counts and shortfalls are those of the exact distances to the last bit.

SceneGraph computes disc-disc, disc-box and disc-capsule pairs in closed form, so on scenes of
discs these checks agree with its queries to rounding; pairs with a polygon go through FCL's
GJK/EPA there, whose positive distances are upper bounds (``mdmp_drake.verify``), and here
they are exact.
"""

import dataclasses as dc
import functools

import numpy as np
import shapely
from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Capsule, Convex, Sphere
from shapely.geometry.polygon import orient

from mdmp_drake.geometry import rotation_2d, shape_vertices
from mdmp_drake.plane_distances import (
    Polygons,
    disc_polygon,
    points_to_boundary,
    polygon_polygon,
    rotations,
)
from mdmp_drake.scene import Disc, Shape
from mdmp_drake.world import convex_vertices

#: Piece kinds: a disc, a convex polygon, a segment grown by a radius (a capsule).
DISC, POLYGON, SEGMENT = "disc", "polygon", "segment"
#: Slack (m) above a pair's need beyond which its separating-axis gap, a lower bound on its
#: distance, shows it clear without the exact distance: far above the rounding of both (the
#: gap and the exact distance agree to about 1e-15 m where they coincide), so no pair's count
#: or shortfall changes.
CLEAR_SLACK = 1e-9


@dc.dataclass
class Piece:
    """A convex piece in the plane, in its body's frame (or the world's).

    Attributes:
        kind: DISC, POLYGON or SEGMENT.
        centre: the disc's centre (2,); for the others the vertices' mean.
        radius: the disc's or the capsule's radius (m); 0 for a polygon.
        vertices: (n, 2) counter-clockwise polygon vertices, or the segment's two ends.
    """

    kind: str
    centre: np.ndarray
    radius: float
    vertices: np.ndarray | None = None

    @functools.cached_property
    def table(self) -> Polygons:
        """The polygon or segment as a one-row ``Polygons`` table."""
        return Polygons.stack([_table(self.vertices)])


def _table(vertices: np.ndarray) -> tuple:
    """(vertices, edges, outward normals, offsets) of a counter-clockwise polygon or a segment
    (its two edges, one each way)."""
    v = np.asarray(vertices, float)
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return v, edges, normals, (normals * v).sum(axis=1)


def _polygon(points: np.ndarray) -> Piece:
    """The convex hull of ``points`` (n, 2) as a counter-clockwise polygon."""
    hull = orient(shapely.convex_hull(shapely.multipoints(np.asarray(points, float))), 1.0)
    v = np.asarray(hull.exterior.coords, float)[:-1]  # counter-clockwise, not closed
    return Piece(POLYGON, v.mean(axis=0), 0.0, v)


def shape_piece(shape: Shape) -> Piece:
    """A scene shape in its body's frame (its offset applied)."""
    x, y, th = (float(v) for v in shape.offset)
    if isinstance(shape, Disc):
        return Piece(DISC, np.array([x, y]), float(shape.radius))
    v = shape_vertices(shape) @ rotation_2d(th).T + [x, y]
    return Piece(POLYGON, v.mean(axis=0), 0.0, v)


def drake_piece(shape, X_WG, hull: np.ndarray | None = None) -> Piece:
    """A SceneGraph shape at its world pose ``X_WG`` (a RigidTransform), as its section by the
    plane z = 0 (the shapes of ``mdmp_drake.world``: spheres centred in it, prisms standing on
    it, capsules lying in it). ``hull``: a ``Convex`` shape's hull vertices when already read
    (``World.hull_vertices``)."""
    R, p = X_WG.rotation().matrix(), X_WG.translation()
    if isinstance(shape, Sphere):
        return Piece(DISC, p[:2].copy(), float(shape.radius()))
    if isinstance(shape, Capsule):
        ends = np.array([p + R[:, 2] * s * shape.length() / 2 for s in (-1.0, 1.0)])[:, :2]
        return Piece(SEGMENT, ends.mean(axis=0), float(shape.radius()), ends)
    if isinstance(shape, DrakeBox):
        a, b = shape.width() / 2, shape.depth() / 2
        local = np.array([[-a, -b, 0.0], [a, -b, 0.0], [a, b, 0.0], [-a, b, 0.0]])
    elif isinstance(shape, Convex):
        local = hull if hull is not None else convex_vertices(shape)
    else:
        raise TypeError(f"no planar section for a {type(shape).__name__}")
    return _polygon((local @ R.T + p)[:, :2])


class PlanarRows:
    """The pieces of a world's geometries (its rows), each on a body at a pose, and the
    clearance of an obstacle's candidate poses to them.

    Args:
        pieces: one piece per row, in its body's frame.
        need: (R,) clearance each row requires (m).
    """

    def __init__(self, pieces: list[Piece], need: np.ndarray):
        self.need = np.asarray(need, float)
        self.kind = np.array([p.kind for p in pieces])
        self.radius = np.array([p.radius for p in pieces], float)
        self.centre = np.array([p.centre for p in pieces], float).reshape(-1, 2)
        self.pose = np.zeros((len(pieces), 3))
        self.groups = {}  # kind -> (rows, local Polygons or None)
        for kind in (DISC, POLYGON, SEGMENT):
            rows = np.flatnonzero(self.kind == kind)
            if len(rows):
                table = None if kind == DISC else Polygons.stack(
                    [_table(pieces[r].vertices) for r in rows])
                self.groups[kind] = (rows, table)
        self._placed = {kind: (rows, self.centre[rows].copy(), table)
                        for kind, (rows, table) in self.groups.items()}
        self._dirty = np.zeros(len(pieces), bool)

    def move(self, rows: np.ndarray, pose) -> None:
        """Put the body of ``rows`` at ``pose`` (x, y, theta)."""
        self.pose[rows] = pose
        self._dirty[rows] = True

    def placed(self) -> dict:
        """kind -> (rows, centres (n, 2), Polygons or None) at the rows' poses (the rows
        moved since the last call placed again)."""
        if not self._dirty.any():
            return self._placed
        for kind, (rows, table) in self.groups.items():
            at = np.flatnonzero(self._dirty[rows])
            if not len(at):
                continue
            rot, shift = rotations(self.pose[rows[at], 2]), self.pose[rows[at], :2]
            _, centres, polys = self._placed[kind]
            centres[at] = np.einsum("kij,kj->ki", rot, self.centre[rows[at]]) + shift
            if table is not None:
                if polys is table:  # first move: the placed table becomes its own
                    polys = Polygons(*(a.copy() for a in dc.astuple(table)))
                    self._placed[kind] = (rows, centres, polys)
                moved = table.take(at).moved(rot, shift)
                for field in dc.fields(Polygons):
                    getattr(polys, field.name)[at] = getattr(moved, field.name)
        self._dirty[:] = False
        return self._placed

    def shortfalls(self, own: list[Piece], poses: np.ndarray, near: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """A body with pieces ``own`` at each of ``poses`` (K, 3) against the rows that
        ``near`` (K, R) marks: (K,) pairs closer than their rows' need, and (K,) their total
        shortfall (need - distance). Each own piece is placed once per pose; a polygon pair
        whose separating-axis gap already clears its need by ``CLEAR_SLACK`` counts nothing
        and skips the exact distance."""
        total, count = np.zeros(len(poses)), np.zeros(len(poses), int)
        rot, shift = rotations(poses[:, 2]), poses[:, :2]
        placed = [_place(piece, rot, shift) for piece in own]
        for kind, (rows, centres, polys) in self.placed().items():
            at, of = np.nonzero(near[:, rows])
            if not len(at):
                continue
            need, radius = self.need[rows[of]], self.radius[rows[of]]
            for piece, here in zip(own, placed, strict=True):
                dist = _distances(piece, here, at, kind, centres[of],
                                  None if polys is None else polys.take(of),
                                  need + radius + CLEAR_SLACK)
                dist = dist - radius
                short = need - dist
                np.add.at(total, at, np.where(short > 0.0, short, 0.0))
                np.add.at(count, at, short > 0.0)
        return count, total


def _place(piece: Piece, rot: np.ndarray, shift: np.ndarray):
    """``piece`` moved by each (rot, shift): its centres (K, 2) for a disc, else its
    Polygons."""
    if piece.kind == DISC:
        return np.einsum("kij,j->ki", rot, piece.centre) + shift
    return piece.table.moved(rot, shift)


def _distances(piece: Piece, placed, at: np.ndarray, kind: str, centres: np.ndarray,
               polys: Polygons | None, clear_above: np.ndarray) -> np.ndarray:
    """(len(at),) signed distances of ``piece`` at the poses ``at`` (``placed``: the piece at
    every pose, from ``_place``) to pieces of ``kind`` (their centres or polygons; their radii
    not yet subtracted). Polygon pairs apart by more than ``clear_above`` get their
    separating-axis gap, a lower bound, instead (``polygon_polygon``)."""
    if piece.kind == DISC:
        c = placed[at]
        if kind == DISC:
            return np.hypot(*(c - centres).T) - piece.radius
        if kind == SEGMENT:
            return points_to_boundary(c[:, None, :], polys) - piece.radius
        return disc_polygon(c, np.full(len(c), piece.radius), polys)
    own = placed.take(at)
    if kind == DISC:
        return disc_polygon(centres, np.zeros(len(centres)), own)
    return polygon_polygon(own, polys, clear_above)


__all__ = ["DISC", "POLYGON", "SEGMENT", "Piece", "PlanarRows", "drake_piece", "shape_piece"]
