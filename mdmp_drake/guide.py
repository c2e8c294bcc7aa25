"""Global guide route: a graph search over the fixed geometry for the receding-horizon planner.

The receding horizon sees about ``horizon`` steps ahead; a wall longer than that between the robot
and the goal is a dead end it cannot plan around. The guide is a cost-to-go field from the goal
on a coarse grid over the workspace (Dijkstra, 8-connected): a cell is blocked when the robot
standing anywhere in it, with any heading, overlaps fixed geometry or leaves the workspace (the
fixed geometry inflated by the radius of a disc the robot surely contains, less the cell's half
diagonal); movable obstacles, inflated the same way, only make their cells dearer
(``MOVABLE_COST``), since the robot may push through them.

Two uses:
* ``target``: where the planner's goal pull aims. When the straight segment to the goal keeps the
  robot's disc clear of fixed geometry the target is the goal itself (the planner as without a
  guide); otherwise it is the farthest point of the route descending the field that is in such
  sight (a carrot), so the robot follows the route around walls and out of dead ends.
* ``reachable``: a blocked cell is surely blocked and a robot path passes through a chain of
  8-adjacent cells, so when the robot's cell has no route to the goal's cell the goal is
  unreachable: a proof, not a guess.

Several routes (``Guide.routes``, for the planner's multi-starts, ``mdmp_drake.starts``): route 1
is the shortest start-to-goal chain of cells on the field; each next one is the shortest on the
field re-computed with the cells near the routes found so far made dearer (``ROUTE_PENALTY``
within ``ROUTE_WIDTH`` of them), so it takes other gaps where the detour is cheap; a route is
dropped as a repeat unless, with each earlier route, it encloses an obstacle (some fixed
geometry or a point of a movable obstacle lies between the two). ``RouteFollower`` makes the
planner's carrot follow one such route all the way, also where the goal is in sight.
``guide_for`` builds a scene's field once per process and robot (``Guide.build`` takes 0.05-0.5
s).
"""

import dataclasses as dc
import heapq
import math
from collections import OrderedDict

import numpy as np
import shapely
import shapely.ops

from mdmp_drake.discs import shape_polygon
from mdmp_drake.geometry import rotation_2d
from mdmp_drake.scale import robot_scale, scaled
from mdmp_drake.scene import Disc, Obstacle, Scene, Shape

#: Extra cost per meter of route inside a movable obstacle (inflated by the robot), relative to
#: one per meter of free space.
MOVABLE_COST = 2.0
#: Grid cell size as a fraction of the robot's blocking radius, and its bounds (m; for a robot
#: of a smaller scale than ``mdmp_drake.scale.REFERENCE_SCALE``, smaller in proportion).
CELL_FRACTION = 0.5
CELL_MIN, CELL_MAX = 0.05, 0.25
#: Clearance (m) beyond the blocking radius that a straight segment keeps from fixed geometry to
#: count as in sight: the planner keeps a margin from walls, so a carrot that the segment reaches
#: only by grazing a corner would pull the robot into that corner. Scaled with the robot, as
#: CELL_MIN.
SIGHT_MARGIN = 0.1
#: Most grid cells along the workspace's longer side (caps the search on large maps).
MAX_CELLS_PER_SIDE = 400
#: Extra cost per meter, relative to free space, of the cells within ROUTE_WIDTH of a route
#: already found, when the next route is searched: a detour of up to that much is preferred to
#: running beside an earlier route.
ROUTE_PENALTY = 2.0
#: Half-width (in blocking radii of the robot) of the band about a route whose cells are made
#: dearer for the next routes: a robot passing within it uses the same gap.
ROUTE_WIDTH = 1.5
#: Scenes whose guide fields ``guide_for`` keeps per process (least recently used dropped).
CACHE_SIZE = 8
_NEIGHBOURS = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]


def _shape_geometry(shape: Shape, pose) -> shapely.Geometry:
    """A scene shape at a body pose (x, y, theta), as a shapely geometry in the world."""
    x, y, th = (float(v) for v in pose)
    R = rotation_2d(th)
    if isinstance(shape, Disc):
        c = R @ np.asarray(shape.offset[:2], float) + [x, y]
        return shapely.Point(c).buffer(shape.radius, quad_segs=16)
    return shapely.Polygon(shape_polygon(shape) @ R.T + [x, y])


def obstacle_geometry(ob: Obstacle) -> shapely.Geometry:
    """The obstacle at its original pose, in the world."""
    return shapely.union_all([_shape_geometry(s, ob.pose) for s in ob.geometry])


def robot_footprint(scene: Scene, pose) -> shapely.Geometry:
    """The robot at ``pose`` (x, y, theta), in the world."""
    return shapely.union_all([_shape_geometry(s, pose) for s in scene.robot.geometry])


def blocking_radius(shapes: list[Shape]) -> float:
    """Radius of a disc about the robot origin that the robot contains at every heading: the
    best over its shapes of the shape's inscribed radius less its offset from the origin."""
    best = 0.0
    for s in shapes:
        if isinstance(s, Disc):
            inner = s.radius
        else:
            poly = shapely.Polygon(shape_polygon(dc.replace(s, offset=[0.0, 0.0, 0.0])))
            inner = poly.exterior.distance(poly.centroid)
            centre = np.asarray(poly.centroid.coords[0]) @ rotation_2d(s.offset[2]).T
            inner -= math.hypot(*(np.asarray(s.offset[:2], float) + centre))
            best = max(best, inner)
            continue
        best = max(best, inner - math.hypot(s.offset[0], s.offset[1]))
    return best


@dc.dataclass
class Guide:
    """The cost-to-go field of one scene (see the module docstring)."""

    origin: np.ndarray      # world (x, y) of cell (0, 0)'s centre
    cell: float             # cell size (m)
    blocked: np.ndarray     # (nx, ny) bool
    cost_to_go: np.ndarray  # (nx, ny) float, inf where no route
    fixed: shapely.Geometry
    radius: float           # the robot's blocking radius (m)
    workspace: tuple[float, float, float, float]
    goal: np.ndarray
    #: (nx, ny) cost per meter of each cell (1 in free space, more inside movable obstacles).
    weight: np.ndarray = dc.field(default_factory=lambda: np.empty(0))
    #: whether the robot's blocking disc at the goal overlaps a movable obstacle: the robot
    #: cannot reach the goal without overlap.
    goal_in_movable: bool = False
    #: a point inside each movable obstacle (what tells routes' gaps apart).
    movable_points: list = dc.field(default_factory=list)
    #: routes from a start, computed once by ``routes``: start (x, y) -> polylines.
    _routes: dict = dc.field(default_factory=dict, repr=False)
    #: the ``geodesic`` field once searched (a scene without fixed geometry never needs it).
    _geodesic: np.ndarray | None = dc.field(default=None, repr=False)
    #: SIGHT_MARGIN at the robot's scale (m).
    sight_margin: float = SIGHT_MARGIN

    @classmethod
    def build(cls, scene: Scene) -> "Guide":
        r = blocking_radius(scene.robot.geometry)
        scale = robot_scale(scene)
        xmin, xmax, ymin, ymax = scene.workspace
        cell = min(max(CELL_FRACTION * r, scaled(CELL_MIN, scale)), scaled(CELL_MAX, scale),
                   max(xmax - xmin, ymax - ymin) / 8)
        cell = max(cell, max(xmax - xmin, ymax - ymin) / MAX_CELLS_PER_SIDE)
        nx, ny = (max(1, math.ceil((xmax - xmin) / cell)), max(1, math.ceil((ymax - ymin) / cell)))
        origin = np.array([xmin + cell / 2, ymin + cell / 2])
        gx, gy = np.meshgrid(origin[0] + cell * np.arange(nx), origin[1] + cell * np.arange(ny),
                             indexing="ij")
        with np.errstate(invalid="ignore"):
            # The coordinates are finite (a validated workspace); symbolic arithmetic elsewhere
            # can leave the FE_INVALID flag set, which the ufunc would report as a warning.
            pts = shapely.points(gx.ravel(), gy.ravel())
        fixed = shapely.union_all([obstacle_geometry(o) for o in scene.obstacles
                                   if o.mode == "fixed"])
        slack = r - cell / math.sqrt(2)
        wall = np.minimum.reduce([gx - xmin, xmax - gx, gy - ymin, ymax - gy])
        blocked = wall < slack
        if not fixed.is_empty:
            blocked |= shapely.distance(pts, fixed).reshape(nx, ny) < slack
        weight = np.ones((nx, ny))
        movable = [obstacle_geometry(o) for o in scene.movable()]
        if movable:
            weight += MOVABLE_COST * _within(pts, movable, r).reshape(nx, ny)
        guide = cls(origin, cell, blocked, np.empty(0), fixed, r,
                    tuple(scene.workspace), np.asarray(scene.goal[:2], float), weight,
                    sight_margin=scaled(SIGHT_MARGIN, scale))
        goal = guide.index(guide.goal)
        guide.movable_points = [g.point_on_surface() for g in movable]
        guide.goal_in_movable = any(shapely.Point(guide.goal).distance(g) < r for g in movable)
        guide.cost_to_go = _dijkstra(blocked, weight, goal, cell)
        if not movable:
            guide._geodesic = guide.cost_to_go
        return guide

    @property
    def geodesic(self) -> np.ndarray:
        """(nx, ny) route length (m) to the goal ignoring movable obstacles, inf where no
        route; searched on first use (only ``route_length`` reads it, where the goal is out
        of sight behind fixed geometry: 0.2-0.5 s saved at 1,000 obstacles without any)."""
        if self._geodesic is None:
            self._geodesic = _dijkstra(self.blocked, np.ones_like(self.weight),
                                       self.index(self.goal), self.cell)
        return self._geodesic

    def index(self, p) -> tuple[int, int]:
        ij = np.floor((np.asarray(p[:2], float) - self.origin) / self.cell + 0.5).astype(int)
        return (int(np.clip(ij[0], 0, self.blocked.shape[0] - 1)),
                int(np.clip(ij[1], 0, self.blocked.shape[1] - 1)))

    def centre(self, ij) -> np.ndarray:
        return self.origin + self.cell * np.asarray(ij, float)

    def reachable(self, x) -> bool:
        """False only when no chain of free cells joins x's cell to the goal's."""
        return bool(np.isfinite(self.cost_to_go[self.index(x)]))

    def route_length(self, x) -> float:
        """Length (m) of the shortest route from x's cell to the goal's, on the grid."""
        return float(self.geodesic[self.index(x)])

    def distance(self, a, b) -> tuple[float, float]:
        """How far a and b are from the goal: straight-line distances when the goal is in sight
        of both, else their route lengths (``_route_distance``)."""
        if self.in_sight(a, self.goal) and self.in_sight(b, self.goal):
            return (math.hypot(*(np.asarray(a[:2]) - self.goal)),
                    math.hypot(*(np.asarray(b[:2]) - self.goal)))
        return self._route_distance(a), self._route_distance(b)

    def _route_distance(self, p) -> float:
        """The route length from p's cell, or in the goal's own cell (a route of length 0) the
        straight distance: a robot converging on the goal there is making progress."""
        if self.index(p) == self.index(self.goal):
            return math.hypot(*(np.asarray(p[:2], float) - self.goal))
        return self.route_length(p)

    def in_sight(self, a, b) -> bool:
        """Whether the robot's blocking disc moving straight from a to b stays clear of fixed
        geometry (the walls are the planner's bounds)."""
        if self.fixed.is_empty:
            return True
        seg = shapely.LineString([np.asarray(a[:2], float), np.asarray(b[:2], float)])
        return shapely.distance(seg, self.fixed) >= self.radius + self.sight_margin

    def route(self, x, length: float) -> list[np.ndarray]:
        """Cell centres from x's cell down the cost-to-go field, about ``length`` m of route."""
        cells = _descend(self.cost_to_go, self.index(x), max(1, int(length / self.cell)))
        return [self.centre(ij) for ij in cells]

    def routes(self, start, k: int) -> list[shapely.LineString]:
        """Up to ``k`` start-to-goal routes that differ in the gaps they take (see the module
        docstring), as polylines from ``start`` (x, y) to the goal; none when the goal is
        unreachable. Computed once per start and kept."""
        key = (float(start[0]), float(start[1]))
        found = self._routes.get(key)
        if found is not None and (len(found[0]) >= k or found[1]):
            return found[0][:k]
        if not self._has_route(start):
            return []
        lines: list[shapely.LineString] = []
        width = ROUTE_WIDTH * max(self.radius, self.cell)
        # Every route leaves the start and reaches the goal: no penalty there, or the next
        # routes would loop round the start to leave it.
        ends = shapely.union_all([shapely.Point(p).buffer(2 * width) for p in
                                  (np.asarray(start[:2], float), self.goal)])
        pts = self._points()
        free_ends = (shapely.distance(pts, ends) > 0).reshape(self.weight.shape)
        weight = self.weight.copy()
        field = self.cost_to_go
        exhausted = False
        for _ in range(k * 2):  # repeats are skipped; give up after as many more searches
            line = self._polyline(start, field)
            if all(self._separated(line, other) for other in lines):
                lines.append(line)
            else:
                exhausted = True
            if len(lines) >= k:
                break
            near = shapely.distance(pts, line).reshape(weight.shape) < width
            weight = weight + ROUTE_PENALTY * (near & free_ends)
            field = _dijkstra(self.blocked, weight, self.index(self.goal), self.cell)
        self._routes[key] = (lines, exhausted and len(lines) < k)
        return lines[:k]

    def route_on(self, start, weight: np.ndarray) -> shapely.LineString | None:
        """The route from ``start`` to the goal down the cost-to-go of this grid with the cell
        costs ``weight`` (the shape of ``blocked``) instead of the guide's own; None when
        ``_has_route`` says there is none."""
        if not self._has_route(start):
            return None
        return self._polyline(start, _dijkstra(self.blocked, weight, self.index(self.goal),
                                               self.cell))

    def _has_route(self, start) -> bool:
        """Whether the goal is reachable from ``start`` and in another cell (else there is no
        route, or none with a gap to choose)."""
        return self.reachable(start) and self.index(start) != self.index(self.goal)

    def cell_centres(self) -> np.ndarray:
        """The centres (n x 2) of the grid's cells, in the order of ``blocked.ravel()``."""
        nx, ny = self.blocked.shape
        gx, gy = np.meshgrid(self.origin[0] + self.cell * np.arange(nx),
                             self.origin[1] + self.cell * np.arange(ny), indexing="ij")
        return np.column_stack([gx.ravel(), gy.ravel()])

    def _separated(self, a: shapely.LineString, b: shapely.LineString) -> bool:
        """Whether an obstacle lies between two routes (in a region they enclose together):
        they take different gaps. A movable obstacle counts when a point of it lies there,
        fixed geometry when more than a cell's area of it does."""
        faces = shapely.union_all(list(shapely.polygonize([a.union(b)]).geoms))
        if faces.is_empty:
            return False
        if faces.intersection(self.fixed).area > self.cell ** 2:
            return True
        return any(faces.contains(p) for p in self.movable_points)

    def _points(self) -> np.ndarray:
        xy = self.cell_centres()
        with np.errstate(invalid="ignore"):  # see build
            return shapely.points(xy[:, 0], xy[:, 1])

    def _polyline(self, start, field: np.ndarray) -> shapely.LineString:
        """The route down ``field`` from start's cell, from start to the goal exactly."""
        cells = _descend(field, self.index(start), field.size)
        pts = [np.asarray(start[:2], float)] + [self.centre(ij) for ij in cells[1:-1]]
        pts.append(self.goal)
        if len(pts) == 2 and np.allclose(pts[0], pts[1]):
            pts[1] = pts[1] + 1e-9  # start on the goal: a route of no length
        return shapely.LineString(pts)

    def target(self, x, lookahead: float) -> np.ndarray:
        """Where the goal pull aims from x: the goal when in sight, else the farthest point of
        the next ``lookahead`` m of route in sight (the route's first cell when none is). The
        route's last cell, when it is the goal's, stands for the goal itself: its centre may be
        up to half a diagonal from the goal, more than the goal tolerance, and a robot pulled
        there would stop short of the goal."""
        if self.in_sight(x, self.goal) or not self.reachable(x):
            return self.goal.copy()
        pts = self.route(x, lookahead)
        for p in reversed(pts[1:]):
            if self.in_sight(x, p):
                return self._goal_for_its_cell(p)
        return self._goal_for_its_cell(pts[min(1, len(pts) - 1)])

    def _goal_for_its_cell(self, p: np.ndarray) -> np.ndarray:
        """The goal when p is the centre of the goal's cell, else p."""
        return self.goal.copy() if self.index(p) == self.index(self.goal) else p


@dc.dataclass
class RouteFollower:
    """The planner's carrot along one route (a polyline to the goal) of a ``Guide``, all the way,
    also where the goal is in sight; the guide's field for reachability and proofs.

    Attributes:
        guide: the scene's guide.
        path: the route, from the start to the goal.
        s: how far along the route (m) the robot has come; never decreases.
    """

    guide: Guide
    path: shapely.LineString
    s: float = 0.0

    @property
    def goal(self) -> np.ndarray:
        return self.guide.goal

    @property
    def goal_in_movable(self) -> bool:
        return self.guide.goal_in_movable

    def reachable(self, x) -> bool:
        return self.guide.reachable(x)

    def route_length(self, x) -> float:
        return self.guide.route_length(x)

    def in_sight(self, a, b) -> bool:
        return self.guide.in_sight(a, b)

    def remaining(self, x) -> float:
        """Route length from x's nearest point on the route to the goal, plus x's distance to
        that point (m)."""
        p = shapely.Point(np.asarray(x[:2], float))
        s = self.path.project(p)
        return self.path.length - s + p.distance(self.path.interpolate(s))

    def distance(self, a, b) -> tuple[float, float]:
        """How far a and b are from the goal along the route (``remaining``)."""
        return self.remaining(a), self.remaining(b)

    def target(self, x, lookahead: float) -> np.ndarray:
        """The farthest point of the route at most ``lookahead`` m ahead of the robot's progress
        that is in sight of x (the goal at the route's end)."""
        if not self.guide.reachable(x):
            return self.guide.goal.copy()
        p = shapely.Point(np.asarray(x[:2], float))
        length = self.path.length
        window = shapely.ops.substring(self.path, self.s, min(length, self.s + 2 * lookahead))
        if window.geom_type == "LineString":  # a Point at the route's end
            self.s = min(length, self.s + window.project(p))
        ahead = self.s + lookahead
        if ahead >= length and self.guide.in_sight(x, self.guide.goal):
            return self.guide.goal.copy()
        step = self.guide.cell
        for t in np.arange(min(ahead, length), self.s, -step):
            q = np.asarray(self.path.interpolate(t).coords[0])
            if self.guide.in_sight(x, q):
                return q
        return np.asarray(self.path.interpolate(min(length, self.s + step)).coords[0])


_CACHE: OrderedDict[str, Guide] = OrderedDict()


def _cache_key(scene: Scene) -> str:
    """What a scene's guide field depends on: the workspace, the robot's shapes, the obstacles'
    modes, shapes and poses, and the goal."""
    return repr((scene.workspace, scene.robot.geometry, scene.goal[:2],
                 [(o.mode, o.geometry, o.pose) for o in scene.obstacles]))


def guide_for(scene: Scene, route: int = 1) -> Guide | RouteFollower:
    """The scene's guide (built once per process and kept for CACHE_SIZE scenes); for
    ``route`` r > 1 a ``RouteFollower`` along route r - 1 of ``Guide.routes`` from the start,
    or the guide itself when the scene has fewer routes."""
    key = _cache_key(scene)
    guide = _CACHE.pop(key, None) or Guide.build(scene)
    _CACHE[key] = guide
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    if route <= 1:
        return guide
    lines = guide.routes(scene.start, route - 1)
    return RouteFollower(guide, lines[route - 2]) if len(lines) >= route - 1 else guide


def _descend(field: np.ndarray, ij: tuple[int, int], steps: int) -> list[tuple[int, int]]:
    """Cells from ij down ``field`` (strictly decreasing), at most ``steps`` moves."""
    out = [ij]
    nx, ny = field.shape
    for _ in range(steps):
        nxt = min(((ij[0] + di, ij[1] + dj) for di, dj in _NEIGHBOURS
                   if 0 <= ij[0] + di < nx and 0 <= ij[1] + dj < ny),
                  key=lambda c: field[c])
        if not field[nxt] < field[ij]:
            break
        ij = nxt
        out.append(ij)
    return out


def _within(pts: np.ndarray, geoms: list, r: float) -> np.ndarray:
    """Whether each point lies closer than r to one of ``geoms``: the distance to their union,
    through a spatial index (the union's distance is O(points x vertices))."""
    near = shapely.STRtree(geoms).query(pts, predicate="dwithin", distance=r)
    out = np.zeros(len(pts), bool)
    out[near[0]] = shapely.distance(pts[near[0]], np.asarray(geoms)[near[1]]) < r
    return out


def _dijkstra(blocked: np.ndarray, weight: np.ndarray, goal: tuple[int, int],
              cell: float) -> np.ndarray:
    """Cost-to-go to ``goal`` over the free cells (8-connected, edge cost = length x the mean
    weight of its two cells); inf where no route."""
    nx, ny = blocked.shape
    dist = np.full((nx, ny), np.inf)
    dist[goal] = 0.0
    heap = [(0.0, goal)]
    steps = [(di, dj, cell * math.hypot(di, dj)) for di, dj in _NEIGHBOURS]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        for di, dj, length in steps:
            a, b = i + di, j + dj
            if not (0 <= a < nx and 0 <= b < ny) or blocked[a, b]:
                continue
            nd = d + length * 0.5 * (weight[i, j] + weight[a, b])
            if nd < dist[a, b]:
                dist[a, b] = nd
                heapq.heappush(heap, (nd, (a, b)))
    return dist
