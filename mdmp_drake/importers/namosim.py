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
- a goal without ``angle`` leaves the heading free (goal angle tolerance pi).
"""

import dataclasses as dc
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.geometry.polygon import orient

from mdmp_drake.result import write_atomic
from mdmp_drake.scene import (
    Box,
    Disc,
    Limits,
    Obstacle,
    Planner,
    Refinement,
    Robot,
    Scene,
    SceneError,
    load_scene_string,
)
from mdmp_drake.scene import Polygon as PolygonShape

#: SVG user units per metre (namosim draws in centimetres).
UNITS_PER_M = 100.0
#: Largest SVG file read, in bytes.
MAX_SVG_BYTES = 20_000_000
#: Points sampled along each curved segment of a path (namosim's robots and goals are drawn as
#: circles of four Bezier arcs; 16 points per arc keep the outline within 0.1 % of the radius).
CURVE_POINTS = 16
#: Robot radius (m) the default dct limits are made for (the paper's disc robot).
REFERENCE_RADIUS = 0.2
#: Two areas agree within this relative tolerance (convexity and rectangle tests).
AREA_RTOL = 1e-6
#: Vertices closer than this (m) are merged, and collinear ones dropped, before the checks.
SIMPLIFY_M = 1e-6
#: Convex pieces of less area (m^2) are slivers of the triangulation along collinear vertices
#: and are dropped (0.1 mm x 0.1 mm: far below any robot's clearance).
SLIVER_M2 = 1e-8


class NamosimError(ValueError):
    """An SVG file that cannot be converted; the message names the file and the element."""


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _fail(source: str, message: str) -> NamosimError:
    return NamosimError(f"{source}: {message}")


def _read_svg(path: Path) -> ET.Element:
    source = str(path)
    try:
        size = path.stat().st_size
        if size > MAX_SVG_BYTES:
            raise _fail(source, f"larger than {MAX_SVG_BYTES} bytes")
        data = path.read_bytes()
    except OSError as e:
        raise _fail(source, f"cannot read: {e.strerror}") from None
    if b"<!ENTITY" in data:
        raise _fail(source, "XML entity declarations are not accepted")
    try:
        root = ET.fromstring(data)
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
    return w / UNITS_PER_M, h / UNITS_PER_M


def _rings(d: str, height: float) -> list[np.ndarray]:
    """Closed outlines of an SVG path, in metres with y up."""
    from svgelements import Close, Line, Move, Path

    rings = []
    for sub in Path(d).as_subpaths():
        pts = []
        for seg in sub:
            if isinstance(seg, Move):
                pts.append(seg.end)
            elif isinstance(seg, Line | Close):
                pts.append(seg.end)
            elif seg.start is not None and seg.end is not None:
                pts.extend(seg.point(t) for t in np.linspace(0, 1, CURVE_POINTS + 1)[1:])
        xy = np.array([[p.x, p.y] for p in pts if p is not None], float)
        if len(xy) >= 3:
            rings.append(np.column_stack([xy[:, 0] / UNITS_PER_M,
                                          height - xy[:, 1] / UNITS_PER_M]))
    return rings


def path_geometry(d: str, height: float, *, what: str):
    """A path's area as a shapely (Multi)Polygon, subpaths combined by the even-odd rule."""
    try:
        rings = _rings(d, height)
    except Exception as e:  # svgelements raises various errors on malformed data
        raise NamosimError(f"{what}: cannot read its path data: {e}") from None
    geom = ShapelyPolygon()
    for ring in rings:
        poly = shapely.make_valid(ShapelyPolygon(ring))
        geom = geom.symmetric_difference(poly)
    geom = geom.simplify(SIMPLIFY_M)
    if geom.is_empty or geom.area <= 0:
        raise NamosimError(f"{what}: its path encloses no area")
    return geom


def _is_convex(poly) -> bool:
    return abs(poly.convex_hull.area - poly.area) <= AREA_RTOL * poly.area


def _merge_one(pieces: list) -> bool:
    """Merge the first two pieces that share an edge and whose union is convex; whether any."""
    for i, a in enumerate(pieces):
        for j in range(i + 1, len(pieces)):
            b = pieces[j]
            if a.intersection(b).length <= SIMPLIFY_M:
                continue
            union = a.union(b).simplify(SIMPLIFY_M)
            if union.geom_type == "Polygon" and _is_convex(union):
                pieces[i] = union
                del pieces[j]
                return True
    return False


def convex_pieces(geom) -> list[ShapelyPolygon]:
    """Convex pieces whose union is ``geom``: a constrained Delaunay triangulation, its
    triangles merged greedily with a neighbour while the union stays convex."""
    polys = [g for g in getattr(geom, "geoms", [geom]) if g.area > SLIVER_M2]
    out = []
    for poly in polys:
        if not poly.interiors and _is_convex(poly):
            out.append(poly)
            continue
        pieces = [t for t in shapely.constrained_delaunay_triangles(poly).geoms
                  if t.area > SLIVER_M2]
        while _merge_one(pieces):
            pass
        out.extend(p for p in pieces if p.area > SLIVER_M2)
    return out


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


def _paths(root: ET.Element) -> dict[str, ET.Element]:
    return {e.get("id"): e for e in root.iter() if _local(e.tag) == "path" and e.get("id")}


def _pose(paths, key: str, height: float, source: str) -> tuple[ShapelyPolygon, float | None]:
    el = paths.get(key)
    if el is None:
        raise _fail(source, f"no <path id={key!r}> for the agent or goal named in <namo_config>")
    what = f"{source}: path {key!r}"
    return path_geometry(el.get("d", ""), height, what=what), _angle(el, what)


def _robot(geom, radius_scale: float) -> Robot:
    c = geom.centroid
    coords = np.asarray(geom.convex_hull.exterior.coords)
    radius = float(np.max(np.hypot(coords[:, 0] - c.x, coords[:, 1] - c.y)))
    lo = [-0.1 * radius_scale, -0.05 * radius_scale, -0.3]
    return Robot(model="dct", geometry=[Disc(radius=radius)],
                 limits=Limits(lower=lo, upper=[-v for v in lo]), time_step=0.1)


def _obstacles(paths, height: float, source: str) -> list[Obstacle]:
    out = []
    for key, el in paths.items():
        kind = el.get("type")
        if kind not in ("wall", "movable"):
            continue
        geom = path_geometry(el.get("d", ""), height, what=f"{source}: {kind} {key!r}")
        if kind == "wall":
            shapes = [PolygonShape(vertices=_vertices(p, (0.0, 0.0))) for p in convex_pieces(geom)]
            out.append(Obstacle(name=key, mode="fixed", pose=[0.0, 0.0, 0.0], geometry=shapes))
        else:
            c = geom.centroid
            out.append(Obstacle(name=key, mode="translate", pose=[c.x, c.y, 0.0],
                                geometry=movable_shapes(geom)))
    return out


def convert(root: ET.Element, *, name: str, source: str = "<svg>") -> Conversion:
    """Convert a parsed namosim SVG into a Scene (validated; NamosimError names the element)."""
    width, height = _viewbox(root, source)
    robot_id, goal_id, others = _agent(root, source)
    paths = _paths(root)
    robot_geom, start_angle = _pose(paths, robot_id, height, source)
    goal_geom, goal_angle = _pose(paths, goal_id, height, source)
    robot_paths = {robot_id, goal_id} | set(others)
    obstacles = _obstacles({k: v for k, v in paths.items() if k not in robot_paths}, height,
                           source)
    probe = _robot(robot_geom, 1.0)
    scale = probe.geometry[0].radius / REFERENCE_RADIUS
    start = [robot_geom.centroid.x, robot_geom.centroid.y, start_angle or 0.0]
    goal = [goal_geom.centroid.x, goal_geom.centroid.y, goal_angle or 0.0]
    distance = math.dist(start[:2], goal[:2])
    planner = Planner(max_steps=max(Planner.max_steps, math.ceil(4 * distance / (0.1 * scale))),
                      goal_tolerance=0.05 * scale,
                      goal_angle_tolerance=math.pi if goal_angle is None else 0.2)
    scene = Scene(name=name, robot=_robot(robot_geom, scale), start=start, goal=goal,
                  workspace=[0.0, width, 0.0, height], obstacles=obstacles, planner=planner,
                  refinement=Refinement(delta=0.01 * scale))
    try:
        scene = load_scene_string(scene.to_yaml(), source=f"{source} (converted)")
    except SceneError as e:
        raise NamosimError(f"the converted scene is not valid: {e}") from None
    notes = [f"agent {a!r} not converted (one robot per scene)" for a in others]
    return Conversion(scene, notes)


def _scene_name(path: Path) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", path.stem).strip("_") or "namosim"


def convert_file(path: str | Path, *, name: str | None = None) -> Conversion:
    """Read and convert a namosim SVG file. Raises NamosimError naming the file and element."""
    path = Path(path)
    return convert(_read_svg(path), name=name or _scene_name(path), source=str(path))


def header(conversion: Conversion, source: str, *, licence: str | None = None) -> str:
    """The comment block written above a converted scene."""
    s = conversion.scene
    lines = [f"Converted from the namosim scenario {source} by `mdmp import namosim`:",
             f"{sum(o.mode == 'fixed' for o in s.obstacles)} walls (convex pieces), "
             f"{sum(o.mode != 'fixed' for o in s.obstacles)} movable obstacles, a disc robot "
             f"of radius {s.robot.geometry[0].radius:.3f} m, map {s.workspace[1]:.2f} x "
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
           "movable_shapes", "path_geometry", "write_scene"]
