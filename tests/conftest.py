"""Shared test fixtures: one scene builder for the tests that write small scenes inline."""

import pytest

from mdmp_drake.loader import load_scene_string
from mdmp_drake.scene import Scene


def build_scene(robot: str = "[!Disc {radius: 0.2}]", obstacles: str = "  []", *,
                name: str = "t", start: str = "[-1.5, 0, 0]", goal: str = "[1.5, 0, 0]",
                model: str = "dct", limits: str = "", workspace: str = "[-2, 2, -1, 1]",
                extra: str = "", check_geometry: bool = False) -> Scene:
    """A scene from YAML pieces.

    Args:
        robot: the robot's geometry, a YAML flow list of shapes.
        obstacles: the obstacle list's lines, each "  - {...}" ("  []" for none).
        name: the scene's name.
        start, goal, workspace: YAML flow lists (m, m, rad; workspace xmin, xmax, ymin, ymax).
        model: the robot's dynamics model.
        limits: a "limits: {lower: [...], upper: [...]}" line for the robot, or "".
        extra: further top-level YAML (planner, weights, refinement sections).
        check_geometry: run the loader's geometric checks (start and goal clear of fixed
            geometry and walls).
    """
    text = f"""
name: {name}
robot:
  model: {model}
  geometry: {robot}
  {limits}
start: {start}
goal: {goal}
workspace: {workspace}
obstacles:
{obstacles}
{extra}
"""
    return load_scene_string(text, check_geometry=check_geometry)


@pytest.fixture
def make_scene():
    """The scene builder ``build_scene``."""
    return build_scene
