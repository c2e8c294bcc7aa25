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
from mdmp_drake.overlap import MIN_LEVER
from mdmp_drake.scene import Scene
from mdmp_drake.world import OBSTACLE, World, centred_disc_radius, geometry_extent

#: Spacing of the overlap samples along the executed path: no point of the robot moves more than
#: this between two samples, in meters.
OVERLAP_RESOLUTION = 0.01
#: Default ghost spacing, in meters (see ``path_ghosts``): 0 joins the path's states by swept
#: hulls instead of dense copies.
GHOST_SPACING = 0.0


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
    out_s = [0.0]
    out_p = [T[0]]
    for k in range(len(T) - 1):
        d = T[k + 1] - T[k]
        m = math.hypot(d[0], d[1]) + extent * abs(d[2])
        n = max(1, math.ceil(m / resolution))
        for j in range(1, n + 1):
            f = j / n
            out_s.append(k + f)
            out_p.append(T[k] + f * d)
    return np.array(out_s), np.array(out_p)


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
                  resolution: float = OVERLAP_RESOLUTION) -> dict[str, ObstacleOverlap]:
    """The paper's {md_ij} for every obstacle along the continuous executed path, and y_i, keyed
    by obstacle name (only the obstacles the path touches)."""
    if not scene.movable():
        return {}
    # Only obstacles within reach of the path can overlap it; welded, as nothing moves them.
    near = ActiveSet(scene, trajectory, clearance=0.0, margin=resolution).members
    world = World(scene, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=False,
                  obstacles=near, anchored=True)
    S, P = path_samples(trajectory, geometry_extent(scene.robot.geometry), resolution)
    best: dict[int, tuple] = {}
    profiles: dict[int, dict[float, float]] = {}
    for s, pose in zip(S, P, strict=True):
        world.set_robot_pose(pose)
        for c in world.robot_contacts(0.0):
            if c.b.kind != OBSTACLE or c.distance >= 0:
                continue
            i = c.b.index
            prof = profiles.setdefault(i, {})
            prof[float(s)] = min(prof.get(float(s), 0.0), c.distance)
            if i not in best or c.distance < best[i][0]:
                best[i] = (c.distance, c.normal.copy(), c.p_b.copy(), pose.copy(), float(s))
    out: dict[str, ObstacleOverlap] = {}
    for i, (phi, n, p_b, pose, s) in best.items():
        ob = scene.obstacles[i]
        y, direction = _push(ob, -phi, n, p_b)
        out[ob.name] = ObstacleOverlap(name=ob.name, y=float(y), depth=float(-phi),
                                       direction=direction, state=pose.tolist(), s=s,
                                       profile=sorted(profiles[i].items()))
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
