"""Planar geometry helpers shared by the planner, the refinement and the disc covers, and the
one place that knows each obstacle mode's displacement: its size, zero, pose and cost.

Displacement of an obstacle by mode (``d``, a sequence of numbers):
- ``translate``: (dx, dy) in meters, a world-frame shift of the pose origin;
- ``rotate``: (dtheta,) in radians, a turn about the pose origin (the pivot);
- ``planar``: (dx, dy, dtheta): first the turn by dtheta about the pivot, then the world-frame
  shift (dx, dy); the displaced pose is (x + dx, y + dy, theta + dtheta) either way, since the
  pivot is the pose origin;
- ``fixed``: none.

Its size |d| (the paper's displacement magnitude, weighted by c_i in the cost) is |(dx, dy)| (m)
for translate, |dtheta| (rad) for rotate and |(dx, dy)| + rho_i |dtheta| (m) for planar, rho_i
the obstacle's ``rho`` or by default its circumradius about the pivot: the farthest any of its
points moves per radian.
"""

import math
from collections.abc import Sequence

import numpy as np
from pydrake.math import RotationMatrix, wrap_to

from mdmp_drake.scene import Box, Disc, Obstacle, Polygon, Shape

#: Displacement entries per obstacle mode (see the module docstring).
DISPLACEMENT_SIZE = {"translate": 2, "rotate": 1, "planar": 3, "fixed": 0}
#: The form of each mode's displacement, as error messages name it.
DISPLACEMENT_FORM = {"translate": "[dx, dy]", "rotate": "[dtheta] or a number",
                     "planar": "[dx, dy, dtheta]", "fixed": "nothing (it is fixed)"}
#: Modes whose displacement shifts the pose origin, and modes whose displacement turns it.
TRANSLATING = ("translate", "planar")
ROTATING = ("rotate", "planar")


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped into [-pi, pi)."""
    return float(wrap_to(float(angle), -math.pi, math.pi))


def rotation_2d(theta: float) -> np.ndarray:
    """The 2 x 2 rotation by ``theta`` (rad) about z."""
    return RotationMatrix.MakeZRotation(float(theta)).matrix()[:2, :2]


def sagitta(radius: float, chord: float) -> float:
    """Largest distance between a chord of length ``chord`` of a disc of ``radius`` and the
    disc's boundary arc, r - sqrt(r^2 - (c/2)^2), in meters; ``radius`` for a chord as long as
    the diameter or longer."""
    half = chord / 2
    return radius - math.sqrt(max(radius * radius - half * half, 0.0))


def polygon_distance(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance (m) from each point (n x 2) to a convex counter-clockwise polygon (m x 2), 0
    inside (vectorised over the points: many points against one polygon)."""
    px, py = pts[:, 0], pts[:, 1]
    dist = np.full(len(pts), np.inf)
    inside = np.ones(len(pts), bool)
    n = len(poly)
    for k in range(n):
        (ax, ay), (bx, by) = poly[k], poly[(k + 1) % n]
        ex, ey, wx, wy = bx - ax, by - ay, px - ax, py - ay
        t = np.clip((wx * ex + wy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        dist = np.minimum(dist, np.hypot(wx - t * ex, wy - t * ey))
        inside &= ex * wy - ey * wx >= 0
    return np.where(inside, 0.0, dist)


def zero_displacement(mode: str) -> list[float]:
    """The displacement of an obstacle left in place: [0, 0] (m) to translate, [0] (rad) to
    rotate, [0, 0, 0] for planar, [] for a fixed one."""
    return [0.0] * DISPLACEMENT_SIZE.get(mode, 0)


def displacement_parts(mode: str, d) -> tuple[list, list]:
    """The translation entries (dx, dy) and the rotation entries (dtheta,) of a displacement
    (either may be empty); the entries are returned as given (numbers or decision variables)."""
    d = list(np.atleast_1d(d))
    shift = d[:2] if mode in TRANSLATING else []
    turn = d[2:3] if mode == "planar" else d[:1] if mode == "rotate" else []
    return shift, turn


def displaced_pose(ob: Obstacle, d) -> np.ndarray:
    """World pose (x, y, theta) of an obstacle displaced by ``d`` (see the module docstring)."""
    shift, turn = displacement_parts(ob.mode, d)
    x, y, th = (float(v) for v in ob.pose)
    dx, dy = (float(v) for v in shift) if shift else (0.0, 0.0)
    return np.array([x + dx, y + dy, th + (float(turn[0]) if turn else 0.0)])


def rotation_length(ob: Obstacle) -> float:
    """Meters of displacement cost per radian of turn: 1 for a rotate obstacle (whose cost is
    in radians), ``rho`` or the circumradius about the pivot for a planar one."""
    if ob.mode != "planar":
        return 1.0
    return float(ob.rho) if ob.rho is not None else geometry_extent(ob.geometry)


def displacement_size(ob: Obstacle, d) -> float:
    """|d|: |(dx, dy)| + rho |dtheta| (rho = ``rotation_length``; see the module docstring)."""
    shift, turn = displacement_parts(ob.mode, d)
    size = float(np.linalg.norm(np.asarray(shift, float))) if shift else 0.0
    return size + (rotation_length(ob) * abs(float(turn[0])) if turn else 0.0)


def displacement_cost(ob: Obstacle, d) -> float:
    """c_i |d|, the obstacle's term of the objective."""
    return float(ob.weight) * displacement_size(ob, d)


def shape_vertices(shape: Shape) -> np.ndarray:
    """In-plane vertices (n x 2) of a Box or Polygon in the shape frame (before the offset)."""
    if isinstance(shape, Box):
        a, b = shape.size[0] / 2, shape.size[1] / 2
        return np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    if isinstance(shape, Polygon):
        return np.asarray(shape.vertices, float)
    raise TypeError(f"{type(shape).__name__} has no vertices")


def shape_extent(shape: Shape) -> float:
    """Largest distance from the body origin to a point of the shape (offset included)."""
    x, y, th = shape.offset
    if isinstance(shape, Disc):
        return math.hypot(x, y) + shape.radius
    v = shape_vertices(shape) @ rotation_2d(th).T + [x, y]
    return float(np.sqrt((v**2).sum(1)).max())


def geometry_extent(shapes: Sequence[Shape]) -> float:
    """Radius of the smallest origin-centred disc holding every shape of a body."""
    return max(shape_extent(s) for s in shapes)


def segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from each point (n x 2) to each segment a_k b_k (a, b: m x 2); m x n.
    A segment with a_k = b_k is its point."""
    ab = b - a
    rel = points[None, :, :] - a[:, None, :]
    den = np.maximum((ab * ab).sum(-1), 1e-300)[:, None]
    t = np.clip((rel * ab[:, None, :]).sum(-1) / den, 0.0, 1.0)
    return np.hypot(*(rel - t[..., None] * ab[:, None, :]).transpose(2, 0, 1))
