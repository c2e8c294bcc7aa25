"""Warnings for scenes that load but look wrong: suspect, not invalid.

A scene can be valid and still not say what its author meant. These checks run when a scene is
loaded (``mdmp_drake.loader``) and each finding is a ``SceneWarning`` (a ``UserWarning``; the
``mdmp`` command prints each as one line on stderr) naming the file and the field:

- two movable obstacles that overlap at rest (the planner then pays to separate them, or the
  verifier refuses every plan that leaves them in place);
- a movable obstacle that overlaps fixed geometry at rest (a crate placed inside a wall);
- an angle outside [-2 pi, 2 pi] (a heading, a pose's or an offset's theta, the goal's angle
  tolerance): angles are radians, and 17 is most likely 17 degrees.

Overlaps are exact signed distances between the obstacles' shapes in the plane
(``mdmp_drake.plane_gradients``), after a broad phase on bounding boxes (shapely's STRtree), so
the check costs little even with thousands of obstacles.
"""

import math
import warnings

import numpy as np
import shapely

from mdmp_drake.geometry import geometry_extent
from mdmp_drake.scene import Scene

#: Largest |angle| (rad) not warned about: a full turn either way. Angles are radians.
ANGLE_LIMIT = 2 * math.pi
#: Overlap (m) below which two shapes at rest count as touching, not overlapping: shapes placed
#: against each other by hand meet to within rounding (exact planar distances, ~1e-16 m), far
#: below this; an overlap a planner would have to resolve is millimetres or more.
OVERLAP_TOL = 1e-6


class SceneWarning(UserWarning):
    """A scene that loads but looks wrong (overlapping obstacles at rest, an angle in
    degrees); the message names the file and the field."""


def _angles(scene: Scene) -> list[tuple[str, float]]:
    """Every angle of the scene (rad) with its field path."""
    out = [("start[2]", scene.start[2]), ("goal[2]", scene.goal[2]),
           ("planner.goal_angle_tolerance", scene.planner.goal_angle_tolerance)]
    for j, shape in enumerate(scene.robot.geometry):
        out.append((f"robot.geometry[{j}].offset[2]", shape.offset[2]))
    for i, ob in enumerate(scene.obstacles):
        out.append((f"obstacles[{i}].pose[2]", ob.pose[2]))
        for j, shape in enumerate(ob.geometry):
            out.append((f"obstacles[{i}].geometry[{j}].offset[2]", shape.offset[2]))
    return out


def angle_warnings(scene: Scene) -> list[tuple[str, str]]:
    """(field, message) for every angle outside [-ANGLE_LIMIT, ANGLE_LIMIT]."""
    return [(field, f"angle {value:g} is outside [-2 pi, 2 pi]: angles are radians "
                    f"({value:g} degrees is {math.radians(value):.4g} rad)")
            for field, value in _angles(scene) if abs(float(value)) > ANGLE_LIMIT]


def _candidate_pairs(scene: Scene) -> list[tuple[int, int]]:
    """Obstacle pairs (i < j, at least one movable) whose bounding boxes at rest meet."""
    obs = scene.obstacles
    if len(obs) < 2:
        return []
    reach = np.array([geometry_extent(ob.geometry) if ob.geometry else 0.0 for ob in obs])
    xy = np.array([ob.pose[:2] for ob in obs], float)
    boxes = shapely.box(xy[:, 0] - reach, xy[:, 1] - reach, xy[:, 0] + reach, xy[:, 1] + reach)
    left, right = shapely.STRtree(boxes).query(boxes, predicate="intersects")
    return [(int(i), int(j)) for i, j in zip(left, right, strict=True)
            if i < j and (obs[i].mode != "fixed" or obs[j].mode != "fixed")]


def overlap_warnings(scene: Scene) -> list[tuple[str, str]]:
    """(field, message) for every movable obstacle that overlaps another movable or fixed
    geometry at rest by more than OVERLAP_TOL, deepest shape pair per obstacle pair."""
    pairs = _candidate_pairs(scene)
    if not pairs:
        return []
    # Imported here: importing the package (the loader) loads no distance machinery until a
    # scene has two obstacles whose bounding boxes meet.
    from mdmp_drake.pair_clearance import shape_core
    from mdmp_drake.plane_gradients import Pieces, signed_distances

    obs = scene.obstacles
    rows_a, rows_b, owners = [], [], []
    for k, (i, j) in enumerate(pairs):
        for sa in obs[i].geometry:
            for sb in obs[j].geometry:
                rows_a.append((shape_core(sa), obs[i].pose))
                rows_b.append((shape_core(sb), obs[j].pose))
                owners.append(k)
    if not owners:
        return []

    def placed(rows):
        return Pieces.stack([core for core, _ in rows]).placed(
            np.array([pose for _, pose in rows], float))

    depth = -signed_distances(placed(rows_a), placed(rows_b)).distance
    deepest = np.full(len(pairs), -np.inf)
    np.maximum.at(deepest, np.asarray(owners), depth)
    out = []
    for (i, j), d in zip(pairs, deepest, strict=True):
        if d <= OVERLAP_TOL:
            continue
        a, b = (j, i) if obs[i].mode == "fixed" else (i, j)  # a is movable
        what = "fixed obstacle" if obs[b].mode == "fixed" else "movable obstacle"
        out.append((f"obstacles[{a}].pose",
                    f"movable obstacle {obs[a].name!r} overlaps {what} {obs[b].name!r} "
                    f"(obstacles[{b}]) by {d:.4g} m at rest"))
    return out


def scene_warnings(scene: Scene) -> list[tuple[str, str]]:
    """(field, message) for everything suspect in a valid scene (see the module docstring)."""
    return angle_warnings(scene) + overlap_warnings(scene)


def warn_scene(scene: Scene, *, source: str = "<scene>", stacklevel: int = 2) -> None:
    """Issue a SceneWarning, "source: field: message", for each of ``scene_warnings``."""
    for field, message in scene_warnings(scene):
        warnings.warn(SceneWarning(f"{source}: {field}: {message}"), stacklevel=stacklevel + 1)


__all__ = ["ANGLE_LIMIT", "OVERLAP_TOL", "SceneWarning", "angle_warnings", "overlap_warnings",
           "scene_warnings", "warn_scene"]
