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
"""

import dataclasses as dc
import heapq
import math

import numpy as np
import shapely

from mdmp_drake.discs import shape_polygon
from mdmp_drake.geometry import rotation_2d
from mdmp_drake.scene import Disc, Obstacle, Scene, Shape

#: Extra cost per meter of route inside a movable obstacle (inflated by the robot), relative to
#: one per meter of free space.
MOVABLE_COST = 2.0
#: Grid cell size as a fraction of the robot's blocking radius, and its bounds (m).
CELL_FRACTION = 0.5
CELL_MIN, CELL_MAX = 0.05, 0.25
#: Clearance (m) beyond the blocking radius that a straight segment keeps from fixed geometry to
#: count as in sight: the planner keeps a margin from walls, so a carrot that the segment reaches
#: only by grazing a corner would pull the robot into that corner.
SIGHT_MARGIN = 0.1
#: Most grid cells along the workspace's longer side (caps the search on large maps).
MAX_CELLS_PER_SIDE = 400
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
    geodesic: np.ndarray    # (nx, ny) route length (m) ignoring movable obstacles
    fixed: shapely.Geometry
    radius: float           # the robot's blocking radius (m)
    workspace: tuple[float, float, float, float]
    goal: np.ndarray

    @classmethod
    def build(cls, scene: Scene) -> "Guide":
        r = blocking_radius(scene.robot.geometry)
        xmin, xmax, ymin, ymax = scene.workspace
        cell = min(max(CELL_FRACTION * r, CELL_MIN), CELL_MAX,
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
        guide = cls(origin, cell, blocked, np.empty(0), np.empty(0), fixed, r,
                    tuple(scene.workspace), np.asarray(scene.goal[:2], float))
        goal = guide.index(guide.goal)
        guide.cost_to_go = _dijkstra(blocked, weight, goal, cell)
        guide.geodesic = (guide.cost_to_go if not movable else
                          _dijkstra(blocked, np.ones_like(weight), goal, cell))
        return guide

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
        of both, else their route lengths."""
        if self.in_sight(a, self.goal) and self.in_sight(b, self.goal):
            return (math.hypot(*(np.asarray(a[:2]) - self.goal)),
                    math.hypot(*(np.asarray(b[:2]) - self.goal)))
        return self.route_length(a), self.route_length(b)

    def in_sight(self, a, b) -> bool:
        """Whether the robot's blocking disc moving straight from a to b stays clear of fixed
        geometry (the walls are the planner's bounds)."""
        if self.fixed.is_empty:
            return True
        seg = shapely.LineString([np.asarray(a[:2], float), np.asarray(b[:2], float)])
        return shapely.distance(seg, self.fixed) >= self.radius + SIGHT_MARGIN

    def route(self, x, length: float) -> list[np.ndarray]:
        """Cell centres from x's cell down the cost-to-go field, about ``length`` m of route."""
        ij = self.index(x)
        out = [self.centre(ij)]
        steps = max(1, int(length / self.cell))
        for _ in range(steps):
            nxt = min(((ij[0] + di, ij[1] + dj) for di, dj in _NEIGHBOURS
                       if 0 <= ij[0] + di < self.blocked.shape[0]
                       and 0 <= ij[1] + dj < self.blocked.shape[1]),
                      key=lambda c: self.cost_to_go[c])
            if not self.cost_to_go[nxt] < self.cost_to_go[ij]:
                break
            ij = nxt
            out.append(self.centre(ij))
        return out

    def target(self, x, lookahead: float) -> np.ndarray:
        """Where the goal pull aims from x: the goal when in sight, else the farthest point of
        the next ``lookahead`` m of route in sight (the route's first cell when none is)."""
        if self.in_sight(x, self.goal) or not self.reachable(x):
            return self.goal.copy()
        pts = self.route(x, lookahead)
        for p in reversed(pts[1:]):
            if self.in_sight(x, p):
                return p
        return pts[min(1, len(pts) - 1)]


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
