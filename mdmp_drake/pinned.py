"""Rotate-only obstacles that no rotation clears of the robot at the start or the goal, or of
fixed geometry.

A rotate-only obstacle turns about its pose's origin (the pivot). When its geometry contains
the pivot, it covers the disc about the pivot of radius r, the distance from the pivot to its
boundary, at every angle. A robot whose footprint at the start or at the goal comes closer to
the pivot than r overlaps the obstacle whatever its angle: every path of the problem begins or
ends in collision with it; a fixed obstacle that comes closer than r overlaps it at every angle
too, and so does another rotate-only obstacle whose own covered disc comes closer than r (at
every angle of both); Definition 1 wants every obstacle clear of fixed geometry and of the
others. Any of these, and no plan is feasible. The check is exact on the
geometry's polygons (a disc is an inscribed polygon, so both r and the footprint err on the
side of calling an obstacle clear), and cheap: the solve can say so before it plans.
"""

import math

import numpy as np
import shapely
import shapely.affinity

from mdmp_drake.guide import obstacle_geometry, robot_footprint
from mdmp_drake.scene import Obstacle, Scene

#: Margin (m) below r that the footprint must come to the pivot: touching is not a collision.
TOUCH = 1e-9
#: Angles (rad) between the rotations ``hit_at_every_angle`` samples (1 degree).
ANGLE_STEP = math.pi / 180


def covered_radius(ob: Obstacle) -> float:
    """Radius of the disc about the obstacle's pivot that it covers at every angle (0 when its
    geometry does not contain the pivot)."""
    body = obstacle_geometry(ob)
    pivot = shapely.Point(ob.pose[0], ob.pose[1])
    if not body.contains(pivot):
        return 0.0
    return float(body.boundary.distance(pivot))


def hit_at_every_angle(ob: Obstacle, target: shapely.Geometry, step: float = ANGLE_STEP) -> bool:
    """Whether the rotate-only obstacle overlaps ``target`` (still) at every angle about its
    pivot. Checked at angles ``step`` apart against ``target`` eroded by e = rho * step / 2
    (rho: the obstacle's farthest point from the pivot): a point of the obstacle at least e
    inside the target at one angle stays inside it within step / 2 either side, so a hit at
    every sample is a hit at every angle (and a miss at a sample is only no proof)."""
    body = obstacle_geometry(ob)
    pivot = shapely.Point(ob.pose[0], ob.pose[1])
    rho = float(shapely.hausdorff_distance(pivot, body))
    if target.distance(pivot) >= rho:
        return False
    inner = target.buffer(-rho * step / 2)
    if inner.is_empty:
        return False
    origin = (float(ob.pose[0]), float(ob.pose[1]))
    return all(shapely.affinity.rotate(body, a, origin=origin, use_radians=True).intersects(inner)
               for a in np.arange(0.0, 2 * math.pi, step))


def pinned_obstacles(scene: Scene) -> list[tuple[str, str]]:
    """(obstacle name, what it overlaps at every angle: "the robot at the start", "the robot
    at the goal", "fixed <name>" or "rotate-only <name>") for each rotate-only obstacle that no
    rotation clears."""
    if not any(o.mode == "rotate" for o in scene.obstacles):
        return []
    fixed = [(f"fixed {o.name}", obstacle_geometry(o)) for o in scene.obstacles
             if o.mode == "fixed"]
    covered = {o.name: covered_radius(o) for o in scene.obstacles if o.mode == "rotate"}
    discs = {o.name: shapely.Point(o.pose[0], o.pose[1]).buffer(covered[o.name], quad_segs=64)
             for o in scene.obstacles if covered.get(o.name, 0.0) > TOUCH}
    out = []
    for ob in scene.obstacles:
        if ob.mode != "rotate":
            continue
        r = covered[ob.name]
        pivot = shapely.Point(ob.pose[0], ob.pose[1])
        others = [(f"the robot at the {where}", robot_footprint(scene, pose))
                  for where, pose in (("start", scene.start), ("goal", scene.goal))]
        others += fixed + [(f"rotate-only {n}", d) for n, d in discs.items() if n != ob.name]
        hit = next((what for what, body in others if body.distance(pivot) < r - TOUCH), None)
        if hit is None:
            hit = next((what for what, body in others[:2] + fixed
                        if hit_at_every_angle(ob, body)), None)
        if hit is not None:
            out.append((ob.name, hit))
    return out


def message(pinned: list[tuple[str, str]]) -> str:
    """Why no plan is feasible, naming each pinned obstacle."""
    parts = [f"{name} overlaps {what}" for name, what in pinned]
    return ("no plan is feasible: " + "; ".join(parts) + " at every angle (a rotate-only "
            "obstacle covers the disc about its pivot out to its boundary, whatever its angle)")
