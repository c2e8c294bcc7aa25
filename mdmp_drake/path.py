"""The executed path and its swept volume: samples along it, the refinement's ghosts, and the
overlaps of the obstacles along it (the paper's {md_ij} and y_i).

The path is piecewise linear in (x, y, theta) between the planner's states. Samples are spaced so
that no point of the robot moves more than a given resolution between two of them (``extent``
is the robot's radius about its origin, so a step (dx, dy, dtheta) moves a robot point by at most
|(dx, dy)| + extent |dtheta|). Every consumer of the path (overlaps after planning, ghosts of
the refinement) samples it through ``path_samples``.
"""

import dataclasses as dc
import math

import numpy as np

from mdmp_drake.active import ActiveSet
from mdmp_drake.geometry import rotation_length
from mdmp_drake.overlap import MIN_LEVER, RobotPairs
from mdmp_drake.scene import Scene, robot_scale, scaled
from mdmp_drake.world import OBSTACLE, World, centred_disc_radius, geometry_extent

#: Spacing of the overlap samples along the executed path: no point of the robot moves more than
#: this between two samples, in meters.
OVERLAP_RESOLUTION = 0.01
#: Default ghost spacing, in meters (see ``path_ghosts``): 0 joins the path's states by swept
#: hulls instead of dense copies.
GHOST_SPACING = 0.0
#: Path samples per SceneGraph query of ``path_overlaps`` (robot copies of its own world).
OVERLAP_BATCH = 16


@dc.dataclass
class ObstacleOverlap:
    """Overlaps of one obstacle along the executed path.

    Attributes:
        name: the obstacle's name (scene.obstacles[i].name).
        y: max |md| (m); for a rotate obstacle, the rotation (rad) clearing it to first order;
            for a planar one the cheaper first-order clearing, |(dx, dy)| + rho |dtheta| (m).
        depth: max |md| in meters (for every mode).
        direction: unit push direction (x, y) at the deepest overlap; for rotate, [sign]; for
            planar (dx, dy, dtheta) per meter of y: [x, y, 0] or [0, 0, sign / rho].
        state: robot state at the deepest overlap.
        s: path parameter (fractional state index) of the deepest overlap.
        profile: [(s, md)] at every sample where the robot touches the obstacle.
    """

    name: str
    y: float
    depth: float
    direction: list[float]
    state: list[float]
    s: float
    profile: list[tuple[float, float]]


@dc.dataclass
class Ghosts:
    """The refinement's fixed copy of the executed path.

    Attributes:
        poses: robot poses (n x 3) welded as ghost geometry.
        capsules: whether consecutive poses are joined by capsules (a single centred disc robot:
            the capsules are the exact swept area, and the poses are the path's states).
        hulls: whether consecutive poses are joined by ``mdmp_drake.world.swept_hulls``
            (``spacing`` 0, any robot: they hold the swept area, and the poses are the
            path's states).
        margin: clearance an obstacle keeps from every ghost so that it is clear of the whole
            continuous path (m): any pose between two ghosts ``spacing`` apart is within
            ``spacing / 2`` of one of them, point by point; with capsules only ``clearance``.
    """

    poses: np.ndarray
    capsules: bool
    margin: float
    hulls: bool = False


def path_samples(trajectory: np.ndarray, extent: float, resolution: float):
    """Samples (s, pose) along the piecewise-linear path so that no robot point moves more than
    ``resolution`` between two samples (``extent``: the robot's radius about its origin)."""
    T = np.asarray(trajectory, float)
    D = np.diff(T, axis=0)
    m = np.hypot(D[:, 0], D[:, 1]) + extent * np.abs(D[:, 2])
    n = np.maximum(1, np.ceil(m / resolution)).astype(int)
    seg = np.repeat(np.arange(len(D)), n)  # segment of each sample after the first
    j = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n) + 1
    f = j / n[seg]
    s = np.concatenate([[0.0], seg + f])
    return s, np.vstack([T[:1], T[seg] + f[:, None] * D[seg]])


def path_ghosts(scene: Scene, trajectory: np.ndarray, *, spacing: float,
                clearance: float) -> Ghosts:
    """The ghosts of the executed path (see ``Ghosts``), with ``clearance`` (m) on top of the
    sampling gap."""
    T = np.asarray(trajectory, float)
    if centred_disc_radius(scene.robot.geometry) is not None:
        return Ghosts(poses=T, capsules=True, margin=clearance)
    if spacing <= 0:  # swept hulls per segment and shape, which hold the whole swept area
        return Ghosts(poses=T, capsules=False, margin=clearance, hulls=True)
    _, poses = path_samples(T, geometry_extent(scene.robot.geometry), spacing)
    return Ghosts(poses=poses, capsules=False, margin=spacing / 2 + clearance)


def path_overlaps(scene: Scene, trajectory: np.ndarray, *,
                  resolution: float | None = None,
                  pairs: RobotPairs | None = None) -> dict[str, ObstacleOverlap]:
    """The paper's {md_ij} for every obstacle along the continuous executed path, and y_i, keyed
    by obstacle name (only the obstacles the path touches).

    The samples are queried in batches, one robot copy per sample: through ``pairs`` (the
    planner's overlap world: robot copies and every movable obstacle at its original pose), or
    else through a world of the obstacles within reach of the path, welded."""
    if not scene.movable():
        return {}
    if resolution is None:  # OVERLAP_RESOLUTION at the robot's scale (``mdmp_drake.scale``)
        resolution = scaled(OVERLAP_RESOLUTION, robot_scale(scene))
    S, P = path_samples(trajectory, geometry_extent(scene.robot.geometry), resolution)
    if pairs is None:
        near = ActiveSet(scene, trajectory, clearance=0.0, margin=resolution).members
        world = World(scene, robot_copies=min(len(P), OVERLAP_BATCH), obstacle_pairs=False,
                      robot_fixed_pairs=False, obstacles=near, anchored=True, illustrate=False)
        pairs = RobotPairs(scene, world, (OBSTACLE,))
    K = pairs.world.robot_copies
    found = []
    for start in range(0, len(P), K):
        poses = P[start:start + K]
        count = len(poses)
        if count < K:
            poses = np.vstack([poses, np.tile(pairs.park, (K - count, 1))])
        copy, other, phi, n, r, _ = pairs.pairs(poses, only=np.arange(count))
        found.append((copy + start, other, phi, n, r))
    copy, other, phi, n, r = (np.concatenate(c) for c in zip(*found, strict=True))
    order = np.argsort(copy, kind="stable")  # along the path, as one query per sample reads
    copy, other, phi, n, r = copy[order], other[order], phi[order], n[order], r[order]
    out: dict[str, ObstacleOverlap] = {}
    for i in np.unique(other):
        mine = np.flatnonzero(other == i)
        deepest = mine[np.argmin(phi[mine])]  # the first of equal depths, as along the path
        ob = scene.obstacles[i]
        # The obstacle's witness point, and the push direction (from the robot towards it).
        p_b = P[copy[deepest], :2] + r[deepest] - phi[deepest] * n[deepest]
        y, direction = _push(ob, -phi[deepest], -n[deepest], p_b)
        profile: dict[float, float] = {}
        for k, d in zip(S[copy[mine]].tolist(), phi[mine].tolist(), strict=True):
            profile[k] = min(profile.get(k, 0.0), d)
        out[ob.name] = ObstacleOverlap(name=ob.name, y=float(y), depth=float(-phi[deepest]),
                                       direction=direction, state=P[copy[deepest]].tolist(),
                                       s=float(S[copy[deepest]]), profile=sorted(profile.items()))
    return out


def _push(ob, depth: float, n: np.ndarray, p_b: np.ndarray) -> tuple[float, list[float]]:
    """(y, direction) of an obstacle overlapped ``depth`` deep with contact normal ``n`` at its
    point ``p_b``: the depth and the normal for translation; for rotation, the first-order
    rotation that clears it and its sign; for planar, the cheaper of the two at first order
    (a shift costs 1 per meter of overlap, a turn rho / lever): y in meters and the direction
    (dx, dy, dtheta) per meter of y."""
    if ob.mode == "translate":
        return depth, [float(n[0]), float(n[1])]
    r = p_b - np.asarray(ob.pose[:2])
    lever = n[1] * r[0] - n[0] * r[1]  # n . (z x r): push along n per unit rotation
    sign = 1.0 if lever >= 0 else -1.0
    if ob.mode == "planar":
        rho = rotation_length(ob)
        if abs(lever) > rho:  # only when rho is set below the circumradius
            return depth * rho / abs(lever), [0.0, 0.0, sign / rho]
        return depth, [float(n[0]), float(n[1]), 0.0]
    # A push through the pivot (lever ~ 0) has no first-order rotation: start from a quarter
    # turn (the refinement grows it up to half a turn, beyond which angles repeat, and the
    # polish shrinks it).
    y = min(depth / max(abs(lever), MIN_LEVER), math.pi / 2)
    return y, [sign]
