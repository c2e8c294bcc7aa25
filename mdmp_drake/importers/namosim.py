"""Import a namosim SVG scenario as a scene.

namosim (a simulator for navigation among movable obstacles, MIT licence) keeps a whole scenario
in one SVG file: ``path`` elements with an ``id``; ``type="wall"`` for static geometry,
``type="movable"`` for movable obstacles; a ``<namo_config>`` child of the root naming each
agent (``<agent agent_id=...>``) and its goals (``<goal goal_id=...>``), each the id of a path
whose centroid is the pose and whose optional ``angle`` attribute is the heading in degrees.
Units and axes follow namosim's own loader (``World.load_from_svg``): the ``viewBox`` must start
at (0, 0); SVG user units are centimetres; the y axis is flipped (y_m = H - y_cm / 100 with H the
viewBox height in metres); a pose is the polygon's centroid.

Conversion:
- each wall becomes one fixed obstacle made of convex counter-clockwise pieces (a constrained
  Delaunay triangulation merged greedily while the union stays convex);
- each movable becomes a translate obstacle at its centroid: a rectangle as a Box, any other
  convex outline as a Polygon, a non-convex one as the convex pieces of one obstacle;
- the (first) agent becomes a disc robot of the circumscribed radius of its outline with the dct
  model, whose linear limits, goal tolerance and refinement increment are the defaults for a
  0.2 m robot scaled by radius / 0.2 (the heading limit is kept), and a step cap that lets it
  cover four times the straight distance to the goal;
- a goal without ``angle`` leaves the heading free (goal angle tolerance pi);
- curved segments are sampled at CURVE_POINTS points; a wall or movable with curves is then
  grown by how far the curves stray from those chords, so that it contains the curved outline
  (the robot's disc is the circumradius of points on its curve, as large as the curve).
"""

import dataclasses as dc
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.geometry.polygon import orient

from mdmp_drake import reading
from mdmp_drake.loader import load_scene_string
from mdmp_drake.result import write_atomic
from mdmp_drake.scene import (
    MAX_COORD,
    MAX_VERTICES,
    Box,
    Disc,
    Limits,
    Obstacle,
    Planner,
    Refinement,
    Robot,
    Scene,
    SceneError,
    polygon_defect,
)
from mdmp_drake.scene import Polygon as PolygonShape

#: SVG user units per metre (namosim draws in centimetres).
UNITS_PER_M = 100.0
#: Largest SVG file read, in bytes.
MAX_SVG_BYTES = 20_000_000
#: Points sampled along each curved segment of a path (namosim's robots and goals are drawn as
#: circles of four Bezier arcs; 16 points per arc keep the outline within 0.1 % of the radius).
CURVE_POINTS = 16
#: Extra points sampled inside each of those CURVE_POINTS sub-arcs to measure how far the curve
#: strays from its chord (the outline is then grown by that much: see ``path_geometry``).
CURVE_CHECK_POINTS = 8
#: Factor on the measured stray: the CURVE_CHECK_POINTS points sit at j / 9 of a sub-arc, so on
#: a smooth sub-arc (its stray near 4 s t (1 - t), s its peak) the largest sampled stray is at
#: least 4 (4/9) (5/9) = 0.988 of the peak; 5 % covers that and a parameter that is not uniform
#: along one sixteenth of a segment.
CURVE_MARGIN = 1.05
#: Robot radius (m) the default dct limits are made for (the paper's disc robot).
REFERENCE_RADIUS = 0.2
#: Two areas agree within this relative tolerance (convexity and rectangle tests).
AREA_RTOL = 1e-6
#: Vertices closer than this (m) are merged, and collinear ones dropped, before the checks.
SIMPLIFY_M = 1e-6
#: Convex pieces of less area (m^2) are slivers of the triangulation along collinear vertices
#: and are dropped (0.1 mm x 0.1 mm: far below any robot's clearance).
SLIVER_M2 = 1e-8
#: Added to the growth of a curved outline (m): Douglas-Peucker (``SIMPLIFY_M``) may move the
#: simplified outline up to SIMPLIFY_M inside the sampled one, and 1 nm covers the rounding of
#: the offset (coordinates below MAX_COORD, relative error near 1e-16).
CURVE_PAD_M = SIMPLIFY_M + 1e-9
#: Mitre limit of that growth: a corner turning by up to 120 degrees (the turns along a sampled
#: curve are a few degrees) keeps a single mitred vertex; a sharper one is cut at twice the
#: growth from the vertex.
CURVE_MITRE_LIMIT = 2.0
#: Curves that stray less than this (m) from their chords are straight to rounding (namosim's
#: maps draw straight walls as Bezier segments with collinear control points: 1e-14 m) and are
#: kept as sampled, like straight segments.
CURVE_STRAIGHT_M = 1e-9
#: Most subpaths in one path element, and most outline points in one file (after curves are
#: sampled): the work of the conversion and of loading the scene it makes grows with them (1,000
#: subpaths of one movable: 0.5 s to convert, 7 s of CPU with the scene's own checks; 2,000:
#: 25 s), so a file past them is refused naming the limit (namosim's own maps have at most 12
#: subpaths in a path and 3,000 points in all).
MAX_SUBPATHS = 1_000
MAX_POINTS = 200_000
#: A turn at a vertex counts as straight (convex) when its cross product is within this
#: fraction of the product of its edge lengths: far inside the loader's own tolerance
#: (``scene.CONVEXITY_RTOL``), so every piece made here passes the loader's convexity check.
MERGE_RTOL = 1e-12
#: A robot outline of less than this fraction of its circumscribed disc's area is not round
#: (namosim's robots are circles drawn as Bezier arcs, 0.97 of the disc, or rectangles): it is
#: kept as its own shape instead of the disc.
ROUND_RATIO = 0.9
#: Largest distance (as a fraction of the robot's radius) the start or the goal is moved out of
#: fixed geometry it overlaps (namosim runs maps whose robot starts a few millimetres inside a
#: wall): a quarter of the radius; a deeper overlap is refused as before. The scene's header and
#: the import's summary say how far each was moved.
NUDGE_RATIO = 0.25
#: Clearance (m) left between a nudged robot and the fixed geometry it was moved out of (well
#: above the loader's contact tolerance).
NUDGE_CLEARANCE_M = 1e-4


class NamosimError(ValueError):
    """An SVG file that cannot be converted; the message names the file and the element."""


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _fail(source: str, message: str) -> NamosimError:
    return NamosimError(f"{source}: {message}")


def _read_svg(path: Path) -> ET.Element:
    source = str(path)
    try:
        text = reading.read_text(path, max_bytes=MAX_SVG_BYTES)
    except reading.ReadError as e:
        raise _fail(source, e.reason) from None
    if "<!ENTITY" in text:
        raise _fail(source, "XML entity declarations are not accepted")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise _fail(source, f"not valid XML: {e}") from None
    if _local(root.tag) != "svg":
        raise _fail(source, f"the root element is <{_local(root.tag)}>, not <svg>")
    return root


def _viewbox(root: ET.Element, source: str) -> tuple[float, float]:
    """(width, height) of the map in metres, from the viewBox (which must start at 0, 0)."""
    text = root.get("viewBox")
    if text is None:
        raise _fail(source, "the <svg> element has no viewBox attribute")
    try:
        x0, y0, w, h = (float(v) for v in re.split(r"[\s,]+", text.strip()))
    except ValueError:
        raise _fail(source, f"viewBox {text!r} is not four numbers") from None
    if x0 != 0 or y0 != 0 or not (w > 0 and h > 0):
        raise _fail(source, f"viewBox {text!r}: namosim maps start at 0 0 and have a size > 0")
    if not max(w, h) / UNITS_PER_M <= MAX_COORD:
        raise _fail(source, f"viewBox {text!r}: the map must be finite and at most {MAX_COORD:g} "
                            f"m ({MAX_COORD * UNITS_PER_M:g} units) across")
    return w / UNITS_PER_M, h / UNITS_PER_M


class _Budget:
    """Outline points left for the rest of a file (MAX_POINTS in all)."""

    def __init__(self, points: int = MAX_POINTS):
        self.points = points

    def spend(self, n: int, what: str) -> None:
        self.points -= n
        if self.points < 0:
            raise NamosimError(f"{what}: the file's outlines pass {MAX_POINTS} points (curves "
                               f"sampled {CURVE_POINTS} points each); simplify the map")


def _stray(seg, ts: np.ndarray) -> float:
    """The largest distance (SVG units) of points sampled densely along ``seg`` between the
    parameters ``ts`` from the chords joining its points at ``ts``."""
    ends = np.asarray(seg.npoint(ts), float)
    fractions = np.arange(1, CURVE_CHECK_POINTS + 1) / (CURVE_CHECK_POINTS + 1)
    inner = ts[:-1, None] + np.diff(ts)[:, None] * fractions[None, :]
    mid = np.asarray(seg.npoint(inner.ravel()), float).reshape(len(ts) - 1, -1, 2)
    a, b = ends[:-1, None, :], ends[1:, None, :]
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=-1, keepdims=True), np.finfo(float).tiny)
    t = np.clip(np.sum((mid - a) * ab, axis=-1, keepdims=True) / length2, 0.0, 1.0)
    stray = np.hypot(*np.moveaxis(mid - (a + t * ab), -1, 0))
    return float(stray.max()) if np.isfinite(stray).all() else 0.0


def _rings(d: str, height: float, transform: str | None, what: str,
           budget: _Budget) -> tuple[list[np.ndarray], float]:
    """Closed outlines of an SVG path, in metres with y up, the ``transform`` applied, and the
    largest distance (m) of its curved segments from the chords that sample them (0 for a path
    of straight segments only)."""
    from svgelements import Close, Line, Matrix, Move, Path

    path = Path(d)
    if transform:
        path *= Matrix(transform)
        path.reify()
    subpaths = list(path.as_subpaths())
    if len(subpaths) > MAX_SUBPATHS:
        raise NamosimError(f"{what}: {len(subpaths)} subpaths, more than {MAX_SUBPATHS}")
    rings, stray = [], 0.0
    ts = np.linspace(0, 1, CURVE_POINTS + 1)
    for sub in subpaths:
        pts = []
        for seg in sub:
            if isinstance(seg, Move | Line | Close):
                pts.append(seg.end)
            elif seg.start is not None and seg.end is not None:
                pts.extend(seg.point(t) for t in ts[1:])
                stray = max(stray, _stray(seg, ts) / UNITS_PER_M)
        budget.spend(len(pts), what)
        xy = np.array([[p.x, p.y] for p in pts if p is not None], float).reshape(-1, 2)
        if not np.isfinite(xy).all():
            raise NamosimError(f"{what}: its path has a coordinate that is not a finite number")
        xy = np.column_stack([xy[:, 0] / UNITS_PER_M, height - xy[:, 1] / UNITS_PER_M])
        if len(xy) and np.abs(xy).max() > MAX_COORD:
            raise NamosimError(f"{what}: its path reaches {np.abs(xy).max():.3g} m, beyond the "
                               f"scene's limit of {MAX_COORD:g} m")
        if len(xy) >= 3:
            rings.append(xy)
    return rings, stray


def _even_odd(polys: list):
    """The even-odd combination of polygons, reduced pairwise (a balanced tree: n log n work
    where a running symmetric difference is n^2)."""
    polys = polys or [ShapelyPolygon()]
    while len(polys) > 1:
        polys = [polys[i].symmetric_difference(polys[i + 1]) if i + 1 < len(polys) else polys[i]
                 for i in range(0, len(polys), 2)]
    return polys[0]


def path_geometry(d: str, height: float, *, what: str, transform: str | None = None,
                  budget: _Budget | None = None, contain: bool = False):
    """A path's area as a shapely (Multi)Polygon, subpaths combined by the even-odd rule.

    Curved segments are sampled at CURVE_POINTS points, a polygon inscribed in the curve; with
    ``contain`` a path with curves is grown by how far its curves stray from those chords
    (times CURVE_MARGIN, plus CURVE_PAD_M), so that it contains the curved outline (a path of
    straight segments is returned as it is).

    Args:
        d: the path data.
        height: the map's height in metres (the y flip).
        what: the element, for errors.
        transform: the element's SVG transform (its own after its ancestors'), or None.
        budget: the outline points left for the file (default: MAX_POINTS for this path).
        contain: grow a curved outline to contain the curves (walls and movables), rather than
            keep the polygon inscribed in them.
    """
    try:
        rings, stray = _rings(d, height, transform, what, budget or _Budget())
    except NamosimError:
        raise
    except Exception as e:  # svgelements raises various errors on malformed data
        raise NamosimError(f"{what}: cannot read its path data: {e}") from None
    geom = _even_odd([shapely.make_valid(ShapelyPolygon(ring)) for ring in rings])
    geom = geom.simplify(SIMPLIFY_M)
    if geom.is_empty or geom.area <= 0:
        raise NamosimError(f"{what}: its path encloses no area")
    if contain and stray > CURVE_STRAIGHT_M:
        # Every point of the curve lies within ``stray`` of a chord, so the polygon grown by the
        # s-neighbourhood (a disc of radius s about each boundary point) contains the curve. A
        # mitred offset contains that neighbourhood: along an edge it is the edge moved out by
        # s; at a convex corner the mitre point is where the two moved edges meet, and both are
        # tangent to the disc about the corner, so the wedge between them holds it; where the
        # mitre would pass CURVE_MITRE_LIMIT * s, GEOS cuts it square to the bisector at that
        # distance (>= s) from the corner, a line that is still outside the disc. Concave
        # corners are exact. A round join would do the same with many more vertices. The offset
        # can leave nearly collinear vertices (a convex piece 0.3 um wide, refused by the
        # loader, in one of namosim's maps): it is grown by SIMPLIFY_M more and simplified
        # again, which moves it at most SIMPLIFY_M back.
        geom = geom.buffer(CURVE_MARGIN * stray + CURVE_PAD_M + SIMPLIFY_M, join_style="mitre",
                           mitre_limit=CURVE_MITRE_LIMIT).simplify(SIMPLIFY_M)
    return geom


def _ring_ccw(poly: ShapelyPolygon) -> list[list[float]]:
    return [list(p) for p in np.asarray(orient(poly, 1.0).exterior.coords)[:-1]]


def _is_convex(poly) -> bool:
    """A polygon without holes whose outline the loader reads as convex."""
    return not poly.interiors and polygon_defect(_ring_ccw(poly)) is None


def _turn_ok(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> bool:
    """Whether the turn p -> q -> r is a left turn or straight (within MERGE_RTOL)."""
    e1, e2 = q - p, r - q
    cross = e1[0] * e2[1] - e1[1] * e2[0]
    return cross >= -MERGE_RTOL * float(np.hypot(*e1) * np.hypot(*e2)) and (
        cross > 0 or float(e1 @ e2) > 0)


def _merge_triangles(triangles: list[list[int]], xy: np.ndarray
                     ) -> list[tuple[list[int], list[int]]]:
    """Hertel-Mehlhorn: drop each diagonal of the triangulation whose two pieces stay convex
    at both of its ends once merged. Each diagonal is looked at once and a merge costs the size
    of the smaller piece's outline plus the merged one's, so the work grows about linearly with
    the triangles (the merge it replaces, a union of every pair of pieces after each merge,
    grew with their cube). The result has at most four times the fewest convex pieces.

    Returns:
        (counter-clockwise vertex indices, the indices of its triangles) per piece.
    """
    cycles: dict[int, list[int]] = dict(enumerate(triangles))
    members: dict[int, list[int]] = {k: [k] for k in cycles}
    owner: dict[tuple[int, int], int] = {}
    for k, cyc in cycles.items():
        for i, a in enumerate(cyc):
            owner[a, cyc[(i + 1) % len(cyc)]] = k
    diagonals = [(a, b) for (a, b) in owner if a < b and (b, a) in owner]
    for a, b in diagonals:
        p, q = owner.get((a, b)), owner.get((b, a))
        if p is None or q is None or p == q:
            continue
        cp, cq = cycles[p], cycles[q]
        i, j = cp.index(b), cq.index(a)
        rot_p = cp[i:] + cp[:i]  # b ... a
        rot_q = cq[j:] + cq[:j]  # a ... b
        if not (_turn_ok(xy[rot_p[-2]], xy[a], xy[rot_q[1]])
                and _turn_ok(xy[rot_q[-2]], xy[b], xy[rot_p[1]])):
            continue
        del owner[a, b], owner[b, a]
        big, small = (p, q) if len(cp) >= len(cq) else (q, p)
        cs = cycles.pop(small)
        for x, y in zip(cs, cs[1:] + cs[:1], strict=True):
            if owner.get((x, y)) == small:
                owner[x, y] = big
        cycles[big] = rot_p + rot_q[1:-1]
        members[big] += members.pop(small)
    return [(cyc, members[k]) for k, cyc in cycles.items()]


def _triangles(poly) -> tuple[list[list[int]], np.ndarray]:
    """A constrained Delaunay triangulation as counter-clockwise vertex index triples."""
    index: dict[tuple[float, float], int] = {}
    tris = []
    for t in shapely.constrained_delaunay_triangles(poly).geoms:
        if t.area <= SLIVER_M2:
            continue
        ids = [index.setdefault((float(x), float(y)), len(index))
               for x, y in list(orient(t, 1.0).exterior.coords)[:-1]]
        tris.append(ids)
    xy = np.array(list(index), float).reshape(-1, 2)
    return tris, xy


def _drop_straight(vertices: list[list[float]]) -> list[list[float]]:
    """The vertices without those where the outline goes straight on (within MERGE_RTOL)."""
    v = np.asarray(vertices, float)
    keep = []
    for i in range(len(v)):
        e1, e2 = v[i] - v[i - 1], v[(i + 1) % len(v)] - v[i]
        cross = e1[0] * e2[1] - e1[1] * e2[0]
        if abs(cross) > MERGE_RTOL * float(np.hypot(*e1) * np.hypot(*e2)) or e1 @ e2 <= 0:
            keep.append(i)
    return [vertices[i] for i in keep] if len(keep) >= 3 else vertices


def _split_large(vertices: list[list[float]]) -> list[list[list[float]]]:
    """A convex polygon of more than MAX_VERTICES vertices as a fan of convex pieces."""
    if len(vertices) <= MAX_VERTICES:
        return [vertices]
    out, step = [], MAX_VERTICES - 2
    for start in range(1, len(vertices) - 1, step):
        out.append([vertices[0], *vertices[start:start + step + 1]])
    return [p for p in out if len(p) >= 3]


def _polygons(geom) -> list[ShapelyPolygon]:
    """The polygons of a geometry, collections of any depth flattened."""
    if geom.geom_type == "Polygon":
        return [geom]
    if hasattr(geom, "geoms"):
        return [p for g in geom.geoms for p in _polygons(g)]
    return []


def convex_pieces(geom) -> list[ShapelyPolygon]:
    """Convex pieces whose union is ``geom``: a constrained Delaunay triangulation, its
    triangles merged across each diagonal while both ends stay convex (``_merge_triangles``);
    every piece passes the loader's convexity check (a piece that would not stays as its
    triangles)."""
    polys = [g for g in _polygons(geom) if g.area > SLIVER_M2]
    out = []
    for poly in polys:
        if _is_convex(poly):
            pieces = [_drop_straight(_ring_ccw(poly))]
        else:
            tris, xy = _triangles(poly)
            pieces = []
            for cyc, members in _merge_triangles(tris, xy):
                verts = _drop_straight(xy[cyc].tolist())
                if polygon_defect(verts) is None:
                    pieces.append(verts)
                else:
                    pieces.extend(xy[tris[t]].tolist() for t in members)
        for verts in pieces:
            out.extend(ShapelyPolygon(v) for v in _split_large(verts))
    return [p for p in out if p.area > SLIVER_M2]


def _vertices(poly: ShapelyPolygon, origin: tuple[float, float]) -> list[list[float]]:
    """Counter-clockwise vertices (no repeated last point), relative to ``origin``."""
    ring = np.asarray(orient(poly.simplify(SIMPLIFY_M), 1.0).exterior.coords)[:-1]
    return [[float(x - origin[0]), float(y - origin[1])] for x, y in ring]


def _rectangle(poly) -> Box | None:
    """The Box (centred at the polygon's centroid) when the polygon is a rectangle."""
    rect = poly.minimum_rotated_rectangle
    if len(poly.exterior.coords) != 5 or abs(rect.area - poly.area) > AREA_RTOL * poly.area:
        return None
    c = np.asarray(rect.exterior.coords)[:3]
    e1, e2 = c[1] - c[0], c[2] - c[1]
    size = [float(np.hypot(*e1)), float(np.hypot(*e2))]
    # The heading of the first side, brought into [-pi/4, pi/4) (a quarter turn swaps sides).
    quarter = math.floor((math.atan2(e1[1], e1[0]) + math.pi / 4) / (math.pi / 2))
    theta = math.atan2(e1[1], e1[0]) - quarter * math.pi / 2
    if quarter % 2:
        size.reverse()
    return Box(size=[round(v, 9) for v in size], offset=[0.0, 0.0, round(theta, 12)])


def movable_shapes(geom) -> list:
    """The shapes of a movable obstacle, in its frame at the centroid."""
    c = (geom.centroid.x, geom.centroid.y)
    if geom.geom_type == "Polygon" and not geom.interiors:
        box = _rectangle(geom)
        if box is not None:
            return [box]
    return [PolygonShape(vertices=_vertices(p, c)) for p in convex_pieces(geom)]


def _angle(el: ET.Element, what: str) -> float | None:
    if el.get("angle") is None:
        return None
    try:
        value = math.radians(float(el.get("angle")))
    except ValueError:
        raise NamosimError(f"{what}: angle {el.get('angle')!r} is not a number") from None
    if not math.isfinite(value):
        raise NamosimError(f"{what}: angle must be finite")
    return value


def _agent(root: ET.Element, source: str) -> tuple[str, str, list[str]]:
    """(robot id, goal id, the ids of the agents not converted) from ``<namo_config>``."""
    config = next((e for e in root if _local(e.tag) == "namo_config"), None)
    if config is None:
        raise _fail(source, "no <namo_config> element under <svg> (is this a namosim map?)")
    agents = [e for e in config.iter() if _local(e.tag) == "agent" and e.get("agent_id")]
    if not agents:
        raise _fail(source, "<namo_config> names no <agent agent_id=...>")
    goals = [e.get("goal_id") for e in agents[0].iter() if _local(e.tag) == "goal"]
    if not goals or not goals[0]:
        raise _fail(source, f"agent {agents[0].get('agent_id')!r} has no <goal goal_id=...>")
    return agents[0].get("agent_id"), goals[0], [a.get("agent_id") for a in agents[1:]]


@dc.dataclass
class Conversion:
    """A converted scenario: the scene and what the conversion left out."""

    scene: Scene
    # Notes for the scene file's header (agents or goals not converted).
    notes: list[str] = dc.field(default_factory=list)


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
#: SVG transform functions and how many numbers each takes.
_TRANSFORM_ARGS = {"matrix": (6,), "translate": (1, 2), "scale": (1, 2), "rotate": (1, 3),
                   "skewX": (1,), "skewY": (1,)}
_TRANSFORM_ITEM = re.compile(r"\s*(\w+)\s*\(([^()]*)\)\s*,?")


def _transform_ok(text: str) -> bool:
    """Whether ``text`` is a list of SVG transform functions with the right number of numbers
    (svgelements reads a malformed one as no transform at all)."""
    pos, found = 0, False
    while pos < len(text.rstrip()):
        m = _TRANSFORM_ITEM.match(text, pos)
        if m is None or m.group(1) not in _TRANSFORM_ARGS:
            return False
        args = [a for a in re.split(r"[\s,]+", m.group(2).strip()) if a]
        if len(args) not in _TRANSFORM_ARGS[m.group(1)] or not all(
                re.fullmatch(_NUMBER, a) for a in args):
            return False
        pos, found = m.end(), True
    return found


def _matrix(e: ET.Element, parents: dict, source: str):
    """The transform of element ``e``: its own ``transform`` after those of its ancestors (an
    svgelements Matrix), or None when nothing transforms it."""
    from svgelements import Matrix

    chain, node = [], e
    while node is not None:
        if node.get("transform"):
            chain.append(node.get("transform"))
        node = parents.get(node)
    matrix = None
    for text in chain:  # svgelements composes left to right: the element's own first
        m = Matrix(text) if _transform_ok(text) else None
        if m is None or not all(map(math.isfinite, (m.a, m.b, m.c, m.d, m.e, m.f))):
            raise _fail(source, f"element {e.get('id')!r}: transform {text!r} is not an SVG "
                                "transform of finite numbers")
        matrix = m if matrix is None else matrix * m
    return matrix


#: The ``type`` attributes of namosim's paths: walls, movable obstacles, and the shape and
#: heading of a robot or goal drawn as a group.
PATH_TYPES = ("wall", "movable", "shape", "orientation")


def _check_path_type(e: ET.Element, parents: dict, source: str) -> None:
    """Refuse a path that namosim's types would not read as meant, rather than let it vanish
    from the scene: an unknown type (``Movable``, ``mov``), a wall or movable without the id
    that names it, or one inside ``<defs>`` (never drawn)."""
    kind, name = e.get("type"), e.get("id")
    what = f"<path> {name!r}" if name else "a <path> without an id"
    if kind is not None and kind not in PATH_TYPES:
        raise _fail(source, f"{what} has type {kind!r}; namosim's path types are "
                            f"{', '.join(PATH_TYPES)} (lower case)")
    if kind in ("wall", "movable"):
        if not name:
            raise _fail(source, f"{what} has type {kind!r}: give it an id (ids name the "
                                "obstacles)")
        p = parents.get(e)
        while p is not None:
            if _local(p.tag) == "defs":
                raise _fail(source, f"{what} of type {kind!r} lies inside <defs>, which is "
                                    "never drawn: move it out of <defs> or delete it")
            p = parents.get(p)


def _paths(root: ET.Element, source: str) -> dict[str, tuple[ET.Element, object]]:
    """Each path element with an id, and its transform (``_matrix``). A group with an id whose
    paths are typed ``shape`` (and ``orientation``), namosim's newer form of a robot or goal, is
    listed under the group's id as its shape path, the orientation path kept as its third
    entry."""
    parents = {child: parent for parent in root.iter() for child in parent}
    out = {}
    for e in root.iter():
        tag = _local(e.tag)
        if tag == "use" or (tag != "path" and e.get("type") in ("wall", "movable", "shape")):
            # Only path outlines are read: anything else would vanish from the scene unsaid.
            raise _fail(source, f"element <{tag}> {e.get('id')!r}: only <path> outlines are "
                                "converted (convert it to a path in the editor first)")
        if tag == "path":
            _check_path_type(e, parents, source)
        if tag == "path" and e.get("id"):
            if e.get("id") in out:
                raise _fail(source, f"two <path> elements have id {e.get('id')!r} (ids name "
                                    "the robot, goals and obstacles, so each must be unique)")
            out[e.get("id")] = (e, _matrix(e, parents, source), None)
    for g in root.iter():
        if _local(g.tag) != "g" or not g.get("id") or g.get("id") in out:
            continue
        typed = {p.get("type"): p for p in g.iter() if _local(p.tag) == "path"}
        if "shape" in typed:
            turn = typed.get("orientation")
            out[g.get("id")] = (typed["shape"], _matrix(typed["shape"], parents, source),
                                None if turn is None else (turn, _matrix(turn, parents, source)))
    return out


def _orientation(entry, what: str) -> float | None:
    """The heading (rad, y up) of an orientation path: from its first point to its last."""
    if entry is None:
        return None
    from svgelements import Matrix, Path

    el, matrix = entry
    try:
        path = Path(el.get("d", ""))
        if matrix is not None:
            path *= Matrix(matrix)
            path.reify()
        first, last = path.first_point, path.current_point
        dx, dy = float(last.x - first.x), float(last.y - first.y)
    except Exception:
        raise NamosimError(f"{what}: its orientation path cannot be read") from None
    if not (math.isfinite(dx) and math.isfinite(dy)) or dx == dy == 0:
        raise NamosimError(f"{what}: its orientation path has no direction")
    return math.atan2(-dy, dx)  # SVG's y axis points down


def _geometry(entry, height: float, what: str, budget: _Budget, contain: bool = False):
    el, matrix, _ = entry
    return path_geometry(el.get("d", ""), height, what=what, transform=matrix, budget=budget,
                         contain=contain)


def _pose(paths, key: str, height: float, source: str, budget: _Budget
          ) -> tuple[ShapelyPolygon, float | None]:
    entry = paths.get(key)
    if entry is None:
        raise _fail(source, f"no <path id={key!r}> for the agent or goal named in <namo_config>")
    what = f"{source}: path {key!r}"
    angle = _angle(entry[0], what)
    return _geometry(entry, height, what, budget), (
        _orientation(entry[2], what) if angle is None else angle)


def _robot(geom, radius_scale: float, heading: float = 0.0) -> Robot:
    """A disc robot of the outline's circumradius about its centroid, or, when the outline is
    not round (less than ROUND_RATIO of that disc's area: namosim's rectangular robots), the
    outline itself in the robot frame at ``heading`` (a Box or convex pieces)."""
    c = geom.centroid
    coords = np.asarray(geom.convex_hull.exterior.coords)
    radius = float(np.max(np.hypot(coords[:, 0] - c.x, coords[:, 1] - c.y)))
    shapes: list = [Disc(radius=radius)]
    if geom.area < ROUND_RATIO * math.pi * radius**2:
        local = affinity.rotate(affinity.translate(geom, -c.x, -c.y), -heading,
                                origin=(0.0, 0.0), use_radians=True)
        shapes = movable_shapes(local)
    lo = [-0.1 * radius_scale, -0.05 * radius_scale, -0.3]
    return Robot(model="dct", geometry=shapes,
                 limits=Limits(lower=lo, upper=[-v for v in lo]), time_step=0.1)


def circumradius(geom) -> float:
    """The largest distance of the outline from its centroid (m)."""
    c = geom.centroid
    coords = np.asarray(geom.convex_hull.exterior.coords)
    return float(np.max(np.hypot(coords[:, 0] - c.x, coords[:, 1] - c.y)))


def _obstacles(paths, height: float, source: str, budget: _Budget
               ) -> tuple[list[Obstacle], list]:
    """The obstacles, and the area of each wall (shapely) for the robot's nudge."""
    out, walls = [], []
    for key, entry in paths.items():
        kind = entry[0].get("type")
        if kind not in ("wall", "movable"):
            continue
        geom = _geometry(entry, height, f"{source}: {kind} {key!r}", budget, contain=True)
        if kind == "wall":
            shapes = [PolygonShape(vertices=_vertices(p, (0.0, 0.0))) for p in convex_pieces(geom)]
            out.append(Obstacle(name=key, mode="fixed", pose=[0.0, 0.0, 0.0], geometry=shapes))
            walls.append(geom)
        else:
            c = geom.centroid
            out.append(Obstacle(name=key, mode="translate", pose=[c.x, c.y, 0.0],
                                geometry=movable_shapes(geom)))
    return out, walls


def nudge(point: list[float], radius: float, walls: list, workspace: list[float]
          ) -> tuple[list[float], float]:
    """``point`` moved the shortest way to where a disc of ``radius`` clears the walls and the
    workspace boundary by NUDGE_CLEARANCE_M, when that is at most NUDGE_RATIO * radius away;
    (the point, how far it moved in m; 0 when it is clear already or too deep to move)."""
    from shapely.geometry import Point, box
    from shapely.ops import nearest_points

    here = Point(point[:2])
    solid = shapely.union_all(walls) if walls else ShapelyPolygon()
    xmin, xmax, ymin, ymax = workspace
    inside = box(xmin + radius, ymin + radius, xmax - radius, ymax - radius)
    if solid.distance(here) >= radius and inside.covers(here):
        return point, 0.0
    # Buffers are polygons inside the true offset curve by at most their sagitta (7.6e-5 of
    # the distance at 64 segments a quarter turn): pad by 1e-4 and check the exact distance.
    pad = radius * (1 + 1e-4) + NUDGE_CLEARANCE_M
    free = box(xmin + pad, ymin + pad, xmax - pad, ymax - pad).difference(
        solid.buffer(pad, quad_segs=64))
    if free.is_empty:
        return point, 0.0
    target = nearest_points(free, here)[0]
    moved = float(here.distance(target))
    if moved > NUDGE_RATIO * radius or solid.distance(target) < radius:
        return point, 0.0
    return [float(target.x), float(target.y), *point[2:]], moved


def convert(root: ET.Element, *, name: str, source: str = "<svg>") -> Conversion:
    """Convert a parsed namosim SVG into a Scene (validated; NamosimError names the element).

    A start or goal whose robot overlaps a wall (or the map's edge) by a little is moved out
    (``nudge``: at most NUDGE_RATIO of the robot's radius) and the notes say by how much."""
    width, height = _viewbox(root, source)
    robot_id, goal_id, others = _agent(root, source)
    paths = _paths(root, source)
    budget = _Budget()
    robot_geom, start_angle = _pose(paths, robot_id, height, source, budget)
    goal_geom, goal_angle = _pose(paths, goal_id, height, source, budget)
    robot_paths = {robot_id, goal_id} | set(others)
    obstacles, walls = _obstacles({k: v for k, v in paths.items() if k not in robot_paths},
                                  height, source, budget)
    radius = circumradius(robot_geom)
    scale = radius / REFERENCE_RADIUS
    robot = _robot(robot_geom, scale, start_angle or 0.0)
    workspace = [0.0, width, 0.0, height]
    notes = []
    states = {}
    for key, geom, angle in (("start", robot_geom, start_angle), ("goal", goal_geom, goal_angle)):
        state, moved = [geom.centroid.x, geom.centroid.y, angle or 0.0], 0.0
        if isinstance(robot.geometry[0], Disc):
            state, moved = nudge(state, radius, walls, workspace)
        if moved > 0:
            notes.append(f"the {key} overlapped a wall or the map's edge: moved {moved * 1000:.1f}"
                         f" mm to ({state[0]:.4f}, {state[1]:.4f}) m, where the robot is clear")
        states[key] = state
    start, goal = states["start"], states["goal"]
    distance = math.dist(start[:2], goal[:2])
    planner = Planner(max_steps=max(Planner.max_steps, math.ceil(4 * distance / (0.1 * scale))),
                      goal_tolerance=0.05 * scale,
                      goal_angle_tolerance=math.pi if goal_angle is None else 0.2)
    scene = Scene(name=name, robot=robot, start=start, goal=goal,
                  workspace=workspace, obstacles=obstacles, planner=planner,
                  refinement=Refinement(delta=0.01 * scale))
    try:
        scene = load_scene_string(scene.to_yaml(), source=f"{source} (converted)")
    except SceneError as e:
        raise NamosimError(f"the converted scene is not valid: {e}") from None
    notes += [f"agent {a!r} not converted (one robot per scene)" for a in others]
    return Conversion(scene, notes)


def _scene_name(path: Path) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", path.stem).strip("_") or "namosim"


def convert_file(path: str | Path, *, name: str | None = None) -> Conversion:
    """Read and convert a namosim SVG file. Raises NamosimError naming the file and element."""
    path = Path(path)
    return convert(_read_svg(path), name=name or _scene_name(path), source=str(path))


def _robot_words(scene: Scene) -> str:
    shape = scene.robot.geometry[0]
    if len(scene.robot.geometry) == 1 and isinstance(shape, Disc):
        return f"a disc robot of radius {shape.radius:.3f} m"
    if len(scene.robot.geometry) == 1 and isinstance(shape, Box):
        return f"a {shape.size[0]:.3f} x {shape.size[1]:.3f} m rectangular robot"
    return f"a robot of {len(scene.robot.geometry)} convex pieces"


def header(conversion: Conversion, source: str, *, licence: str | None = None) -> str:
    """The comment block written above a converted scene."""
    s = conversion.scene
    lines = [f"Converted from the namosim scenario {source} by `mdmp import namosim`:",
             f"{sum(o.mode == 'fixed' for o in s.obstacles)} walls (convex pieces), "
             f"{sum(o.mode != 'fixed' for o in s.obstacles)} movable obstacles, {_robot_words(s)}"
             f", map {s.workspace[1]:.2f} x "
             f"{s.workspace[3]:.2f} m (namosim's centimetres, y axis flipped).",
             *conversion.notes]
    if licence:
        lines.append(licence)
    return "".join(f"# {ln}\n" for ln in lines)


def write_scene(conversion: Conversion, path: str | Path, *, source: str,
                licence: str | None = None) -> Path:
    """Write the converted scene as YAML with its header, atomically."""
    return write_atomic(path, header(conversion, source, licence=licence)
                        + conversion.scene.to_yaml())


__all__ = ["Conversion", "NamosimError", "convert", "convert_file", "convex_pieces",
           "movable_shapes", "nudge", "path_geometry", "write_scene"]
