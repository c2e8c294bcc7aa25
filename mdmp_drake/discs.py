"""Bounding discs: the paper's sphere approximation of a box or polygon.

The paper represents every obstacle by "minimum volume spheres" that tightly enclose it, and
measures the robot-obstacle overlap on those spheres. ``cover_with_discs`` builds such a cover for
a ``Box`` or convex ``Polygon``: the shape is cut along a grid of cells aligned with its minimum-
area bounding rectangle, and each non-empty piece (a convex polygon) gets its minimum enclosing
circle (shapely clips, measures and encloses). Every piece lies in its disc, so the union of the
discs CONTAINS the shape; the price is the discs' excess, measured by

    error = max over points p of the union of the distance from p to the shape   (meters),

the one-sided Hausdorff distance from the cover to the shape. A finer grid lowers it (square
cells of side s give about 0.21 s). ``scene_with_disc_covers`` swaps the geometry of chosen
obstacles for their covers, so a solve can compare the approximation against the exact shapes.

All lengths are in meters, angles in radians; shapes and discs are placed by their ``offset``
(x, y, theta) in their body frame, and the discs returned have their centres (x, y) in that body
frame (theta = 0).
"""

import copy
import math
from collections.abc import Iterable, Sequence

import numpy as np
import shapely

from mdmp_drake.geometry import polygon_distance, rotation_2d
from mdmp_drake.scene import Box, Disc, Polygon, Scene, SceneError, Shape, validate_scene

#: Default largest excess of a cover over its shape, in meters (see the module docstring).
DEFAULT_MAX_ERROR = 0.05
#: Most discs ``cover_with_discs`` builds for one shape.
MAX_DISCS = 256
#: Relative padding of every disc radius, so that points exactly on a disc's circle (a box
#: corner, say) stay inside it after rounding.
RADIUS_PAD = 1e-9
#: Points per circle used to measure a cover's error.
ERROR_SAMPLES = 720


# ------------------------------------------------------------------------------------------------
# Planar geometry helpers (shapely)
# ------------------------------------------------------------------------------------------------


def shape_polygon(shape: Box | Polygon) -> np.ndarray:
    """Vertices (n x 2, counter-clockwise) of a box or polygon in its body frame (offset applied),
    in meters."""
    if isinstance(shape, Box):
        a, b = shape.size[0] / 2.0, shape.size[1] / 2.0
        v = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    elif isinstance(shape, Polygon):
        v = np.asarray(shape.vertices, float).reshape(-1, 2)
    else:
        raise TypeError(f"expected a Box or Polygon, got {type(shape).__name__}")
    x, y, th = (float(t) for t in shape.offset)
    return v @ rotation_2d(th).T + [x, y]


def minimum_enclosing_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest circle (centre (x, y), radius) holding every point (m), by shapely (GEOS's
    minimum bounding circle)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    if len(pts) == 0:
        raise ValueError("no points")
    geom = shapely.MultiPoint(pts)
    radius = float(shapely.minimum_bounding_radius(geom))
    if radius == 0.0:
        return pts[0].copy(), 0.0
    # The circle comes as a regular polygon about its centre: its centroid is the centre.
    centre = shapely.minimum_bounding_circle(geom).centroid
    return np.array([centre.x, centre.y]), radius


def _min_area_frame(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The minimum-area bounding rectangle of a convex polygon, as (R, lo, hi): the columns of R
    are its axes and lo, hi its corner coordinates along them. One of its sides lies along an
    edge of the polygon (rotating calipers)."""
    best = None
    n = len(poly)
    for k in range(n):
        e = poly[(k + 1) % n] - poly[k]
        norm = float(np.linalg.norm(e))
        if norm == 0:
            continue
        u = e / norm
        R = np.column_stack([u, [-u[1], u[0]]])
        local = poly @ R
        lo, hi = local.min(0), local.max(0)
        area = float(np.prod(hi - lo))
        if best is None or area < best[0] - 1e-15:
            best = (area, R, lo, hi)
    _, R, lo, hi = best
    # Put the long side first (the axis the strips of a one-row grid run across).
    if hi[1] - lo[1] > hi[0] - lo[0]:
        R = np.column_stack([R[:, 1], -R[:, 0]])
        local = poly @ R
        lo, hi = local.min(0), local.max(0)
    return R, lo, hi


# ------------------------------------------------------------------------------------------------
# Covers
# ------------------------------------------------------------------------------------------------


def _grid_cover(poly: np.ndarray, R: np.ndarray, lo: np.ndarray, hi: np.ndarray, kx: int,
                ky: int, *, skip_empty: bool = False) -> list[tuple[np.ndarray, float]] | None:
    """Discs (centre, radius) of a kx x ky grid over the bounding rectangle (R, lo, hi), one per
    cell that holds part of the polygon (clipped by shapely in the rectangle's frame). A cell
    that holds none is skipped when ``skip_empty``; otherwise the grid is refused (None)."""
    local = shapely.Polygon(poly @ R)
    xs = np.linspace(lo[0], hi[0], kx + 1)
    ys = np.linspace(lo[1], hi[1], ky + 1)
    scale = max(float(np.max(hi - lo)), 1e-300)
    discs = []
    for a in range(kx):
        for b in range(ky):
            piece = local.intersection(shapely.box(xs[a], ys[b], xs[a + 1], ys[b + 1]))
            if piece.geom_type != "Polygon" or piece.area <= 1e-12 * scale * scale:
                if skip_empty:
                    continue
                return None
            c, r = minimum_enclosing_circle(np.asarray(piece.exterior.coords))
            discs.append((R @ c, r * (1.0 + RADIUS_PAD) + 1e-15))
    return discs


def cover_error(shape: Box | Polygon, discs: Sequence[Disc]) -> float:
    """The excess of a disc cover over its shape, in meters: the largest distance from a point
    of the union of the discs to the shape (0 when the discs lie within the shape).

    The union's farthest point lies on one of the circles; each circle is sampled densely
    (``ERROR_SAMPLES`` points) and also at its points along the polygon's outward edge normals,
    so the value is exact for boxes and accurate to about 1e-5 of a radius otherwise.
    """
    poly = _ccw(shape_polygon(shape))
    n = len(poly)
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    phi = np.linspace(0.0, 2.0 * math.pi, ERROR_SAMPLES, endpoint=False)
    ring = np.column_stack([np.cos(phi), np.sin(phi)])
    dirs = np.vstack([ring, normals.reshape(n, 2)])
    if not discs:
        return 0.0
    centres = np.array([d.offset[:2] for d in discs], float)
    radii = np.array([d.radius for d in discs], float)
    pts = (centres[:, None, :] + radii[:, None, None] * dirs[None]).reshape(-1, 2)
    return float(polygon_distance(poly, pts).max())


def _ccw(poly: np.ndarray) -> np.ndarray:
    """The vertices in counter-clockwise order."""
    return poly if shapely.LinearRing(poly).is_ccw else poly[::-1]


def _as_discs(cells: list[tuple[np.ndarray, float]]) -> list[Disc]:
    return [Disc(radius=float(r), offset=[float(c[0]), float(c[1]), 0.0]) for c, r in cells]


def _grids(count: int) -> list[tuple[int, int]]:
    """Grid sizes (kx, ky) with kx * ky = count, the strips (count, 1) first."""
    return [(count // ky, ky) for ky in range(1, count + 1) if count % ky == 0]


def _square_grids(size: np.ndarray, limit: int) -> list[tuple[int, int]]:
    """Grids of nearly square cells over a rectangle of ``size`` (long side first), ordered by
    the number of cells: for each kx along the long side, the one or two ky closest to square
    cells. Square cells minimise the error for a given cell area."""
    ratio = float(size[1] / size[0]) if size[0] > 0 else 1.0
    out = set()
    for kx in range(1, limit + 1):
        t = kx * ratio
        for ky in {max(1, math.floor(t)), max(1, math.ceil(t))}:
            if kx * ky <= limit:
                out.add((kx, ky))
    return sorted(out, key=lambda g: (g[0] * g[1], g[1]))


def _best_of_count(shape: Box | Polygon, poly: np.ndarray, frame, count: int) -> list[Disc]:
    """The cover of ``count`` discs with the smallest error among the grids kx * ky = count."""
    best, best_err = None, math.inf
    for kx, ky in _grids(count):
        cells = _grid_cover(poly, *frame, kx, ky)
        if cells is None:
            continue
        discs = _as_discs(cells)
        err = cover_error(shape, discs)
        if err < best_err - 1e-12:
            best, best_err = discs, err
    if best is None:  # the strips (count x 1) hold part of any convex shape of positive area
        raise ValueError(f"cannot cut the shape into {count} pieces of positive area")
    return best


def cover_with_discs(shape: Shape, *, count: int | None = None,
                     max_error: float = DEFAULT_MAX_ERROR) -> list[Disc]:
    """Bounding discs whose union contains ``shape`` (the paper's bounding spheres).

    The shape is cut along a kx x ky grid aligned with its minimum-area bounding rectangle (kx
    cells along the long side) and each piece gets its minimum enclosing circle. With ``count``,
    the grid of that many cells with the smallest error (see ``cover_error``) is returned; with
    ``max_error``, the coarsest grid of nearly square cells that meets it. More discs do not
    always fit tighter: two discs over the halves of a square bulge further than its one
    circumcircle.

    Args:
        shape: a Box or convex Polygon (its offset respected). A Disc is returned as it is.
        count: the exact number of discs; every grid kx * ky = count whose cells all hold part
            of the shape is considered (the strips count x 1 always qualify). When given,
            ``max_error`` is not used.
        max_error: without ``count``, the cover of the coarsest grid of nearly square cells
            (cells holding no part of the shape dropped; at most ``MAX_DISCS`` discs) whose
            error is at most this many meters.

    Returns:
        Discs with centres and radii in meters, in the shape's body frame (the frame its offset
        is expressed in), theta 0.

    Raises:
        ValueError: count < 1 or above MAX_DISCS, max_error not > 0, or no cover of at most
            MAX_DISCS discs meets max_error.
        TypeError: shape is not a Disc, Box or Polygon.
    """
    if isinstance(shape, Disc):
        return [copy.deepcopy(shape)]
    if not isinstance(shape, Box | Polygon):
        raise TypeError(f"expected a Disc, Box or Polygon, got {type(shape).__name__}")
    poly = _ccw(shape_polygon(shape))
    R, lo, hi = _min_area_frame(poly)
    if count is not None:
        if isinstance(count, bool) or int(count) != count or not 1 <= count <= MAX_DISCS:
            raise ValueError(f"count must be an integer in [1, {MAX_DISCS}], got {count!r}")
        return _best_of_count(shape, poly, (R, lo, hi), int(count))
    if not (math.isfinite(max_error) and max_error > 0):
        raise ValueError(f"max_error must be a finite number > 0 (m), got {max_error!r}")
    smallest = math.inf
    for kx, ky in _square_grids(hi - lo, MAX_DISCS):
        cells = _grid_cover(poly, R, lo, hi, kx, ky, skip_empty=True)
        discs = _as_discs(cells)
        err = cover_error(shape, discs)
        smallest = min(smallest, err)
        if err <= max_error:
            return discs
    raise ValueError(f"no cover of at most {MAX_DISCS} discs has an error of at most "
                     f"{max_error} m (the best reaches {smallest:.3g} m)")


def cover_geometry(shapes: Sequence[Shape], *, count: int | None = None,
                   max_error: float = DEFAULT_MAX_ERROR) -> list[Disc]:
    """The discs covering every shape of a body (``cover_with_discs`` shape by shape; discs
    are kept as they are), in the body frame."""
    out: list[Disc] = []
    for shape in shapes:
        out.extend(cover_with_discs(shape, count=count, max_error=max_error))
    return out


def scene_with_disc_covers(scene: Scene, *, names: Iterable[str] | None = None,
                           count: int | None = None, max_error: float = DEFAULT_MAX_ERROR
                           ) -> Scene:
    """A copy of ``scene`` in which the chosen obstacles' shapes are replaced by bounding discs.

    Each Box or Polygon of a chosen obstacle becomes ``cover_with_discs(shape, count=count,
    max_error=max_error)``; its Discs stay. Poses, modes, weights and every other setting are
    unchanged, so a solve of the copy is the paper's sphere approximation of the original.
    The covers are larger than the shapes: obstacles that were apart may touch once covered.

    Args:
        scene: the scene (not modified).
        names: the obstacles to cover; None covers every movable (not fixed) obstacle.
        count: discs per shape (see ``cover_with_discs``).
        max_error: largest excess of a cover over its shape, in meters, when count is None.

    Raises:
        SceneError: a name matches no obstacle (the message lists the names).
    """
    out = copy.deepcopy(scene)
    if names is None:
        chosen = {o.name for o in out.movable()}
    else:
        chosen = set(names)
        known = {o.name for o in out.obstacles}
        unknown = sorted(chosen - known)
        if unknown:
            raise SceneError(f"no obstacle named {', '.join(map(repr, unknown))} "
                             f"(obstacles: {', '.join(sorted(known))})")
    for ob in out.obstacles:
        if ob.name in chosen:
            ob.geometry = cover_geometry(ob.geometry, count=count, max_error=max_error)
    return validate_scene(out, source=f"{scene.name} (disc covers)")


__all__ = [
    "DEFAULT_MAX_ERROR",
    "MAX_DISCS",
    "cover_error",
    "cover_geometry",
    "cover_with_discs",
    "minimum_enclosing_circle",
    "scene_with_disc_covers",
    "shape_polygon",
]
