"""Robot dynamics models as scalar-convertible Drake LeafSystems."""

from .robots import (
    DEFAULT_LIMITS,
    MODEL_INPUTS,
    MODEL_NAMES,
    BodyVelocityRobot,
    BodyVelocityRobot_,
    DctRobot,
    DctRobot_,
    PointRobot,
    PointRobot_,
    RobotParams,
    discrete_step_expressions,
    make_robot,
    step,
)

__all__ = [
    "DEFAULT_LIMITS",
    "MODEL_INPUTS",
    "MODEL_NAMES",
    "BodyVelocityRobot",
    "BodyVelocityRobot_",
    "DctRobot",
    "DctRobot_",
    "PointRobot",
    "PointRobot_",
    "RobotParams",
    "discrete_step_expressions",
    "make_robot",
    "step",
]
