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

The arithmetic lives in ``mdmp_drake.scene``, and this module only re-exports it under the
name of the concept: the scene's default goal tolerance (``scene.default_goal_tolerance``)
follows the same rule, and the imports keep pointing one way (scale -> scene).
"""

from mdmp_drake.scene import (
    GOAL_TOLERANCE,
    REFERENCE_SCALE,
    default_goal_tolerance,
    robot_extent,
    robot_scale,
    robot_step,
    scale_factor,
    scaled,
)

__all__ = ["GOAL_TOLERANCE", "REFERENCE_SCALE", "default_goal_tolerance", "robot_extent",
           "robot_scale", "robot_step", "scale_factor", "scaled"]
