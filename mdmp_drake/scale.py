"""The robot's scale: one length that the planner's tolerances follow.

The planner's tolerances (how close counts as at the goal, how little progress counts as a
stall, the clearance kept from walls, the guide grid's finest cell, ...) were written as lengths
for robots of about 0.2 m that move about 0.1 m a step. A robot ten or a hundred times smaller
would be "at the goal" before it moves and "stalled" while it crawls at full speed. Each such
tolerance is therefore its absolute value times ``scale_factor``:

    tolerance = absolute * min(1, robot_scale / REFERENCE_SCALE)

with ``robot_scale`` the larger of the robot's size (the radius of the smallest origin-centred
disc holding its shapes) and its longest step (the planar distance its control limits cover in one
time step). A robot at least REFERENCE_SCALE in size or step keeps every tolerance as it is (all
bundled scenes do: their scales are 0.11-0.44 m); a smaller one gets every tolerance shrunk in
proportion. The step counts as well as the size because a small robot that moves far per step
(the 2 cm disc of ``rotation_discs``, 0.11 m a step) plans on the scale of its motion.

This module imports only the scene, the geometry and the robot systems, so the verifier may use
it too.
"""

import math

import numpy as np

from mdmp_drake.geometry import geometry_extent
from mdmp_drake.scene import Scene
from mdmp_drake.systems import RobotParams, make_robot

#: Robot scale (m) from which every tolerance keeps its absolute value: below the smallest
#: bundled scale (0.1118 m, the step of the bundled dct limits 0.1 x 0.05 m), so that every
#: bundled scene plans with its tolerances unchanged to the bit.
REFERENCE_SCALE = 0.1


def robot_extent(scene: Scene) -> float:
    """Radius (m) of the smallest disc about the robot origin that holds all its shapes."""
    return float(geometry_extent(scene.robot.geometry))


def robot_step(scene: Scene) -> float:
    """Largest planar distance (m) the robot covers in one time step: the norm of the bounds of
    its first two inputs (an unbounded input counted as 1, as
    ``mdmp_drake.transcription.step_reach`` does), times the time step for a continuous model."""
    lo, hi = scene.control_limits()
    bound = np.maximum(np.abs(lo), np.abs(hi))
    bound = np.where(np.isfinite(bound), bound, 1.0)
    planar = float(np.linalg.norm(bound[:2]))
    system = make_robot(scene.robot.model, RobotParams(time_step=scene.robot.time_step,
                                                       lower=tuple(lo), upper=tuple(hi)))
    return planar if system.is_discrete() else planar * scene.robot.time_step


def robot_scale(scene: Scene, *, step: float | None = None) -> float:
    """The robot's scale (m): the larger of its extent and its longest step.

    Args:
        scene: a validated scene.
        step: the robot's longest step (m) when its system is not the scene's model (a user's
            LeafSystem); None computes it from the scene (``robot_step``).
    """
    return max(robot_extent(scene), robot_step(scene) if step is None else float(step))


def scale_factor(scale: float) -> float:
    """How much the planner's absolute tolerances shrink for a robot of scale ``scale`` (m):
    min(1, scale / REFERENCE_SCALE); 1 for a scale that is not a positive finite number."""
    if not (math.isfinite(scale) and scale > 0.0):
        return 1.0
    return min(1.0, scale / REFERENCE_SCALE)


def scaled(absolute: float, scale: float) -> float:
    """An absolute tolerance (m) for a robot of scale ``scale`` (m):
    ``absolute * scale_factor(scale)``; exactly ``absolute`` at or above REFERENCE_SCALE."""
    factor = scale_factor(scale)
    return absolute if factor == 1.0 else absolute * factor
