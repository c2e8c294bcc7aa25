"""Scenes that the paper's two phases alone do not solve, for tests and ``benchmarks/quality.py``.

* ``pivot_scene``: a rotate-only bar across the straight path, pivoting on it, with a low overlap
  weight, so the planning phase drives through the pivot, which no rotation clears (the held-out
  case of issue 13); there is room round the bar's ends. Slanted (the default), a raised overlap
  weight keeps the path off the pivot; square across the path, it takes treating the bar as fixed
  and the guide route round it.
* ``building_scene``: a 12 m x 8 m floor split by two 6.5 m walls (three times the receding
  horizon's ~2 m reach) into rooms joined by a corridor that doubles back.
* ``walled_off_scene``: the same floor with the goal's room closed by four walls.
"""

from mdmp_drake.loader import load_scene_string
from mdmp_drake.scene import Scene

_DISC_ROBOT = """
name: {name}
robot: {{model: dct, geometry: [!Disc {{radius: 0.2}}]}}
start: {start}
goal: {goal}
workspace: {workspace}
obstacles:
{obstacles}
"""


def _fixed_box(name: str, x: float, y: float, w: float, h: float) -> str:
    return (f"  - {{name: {name}, mode: fixed, pose: [{x}, {y}, 0], "
            f"geometry: [!Box {{size: [{w}, {h}]}}]}}")


def pivot_scene(*, square: bool = False) -> Scene:
    """The straddled pivot (see the module docstring)."""
    theta, length = (0.0, 2.4) if square else (0.8, 2.0)
    bar = (f"  - {{name: pivot, mode: rotate, pose: [0, 0, {theta}], M: 10, "
           f"geometry: [!Box {{size: [0.3, {length}]}}]}}")
    return load_scene_string(_DISC_ROBOT.format(
        name="pivot_square" if square else "pivot", start="[-2, 0, 0]", goal="[2, 0, 0]",
        workspace="[-3, 3, -2, 2]", obstacles=bar))


def building_scene() -> Scene:
    """Rooms joined by a corridor that doubles back (see the module docstring)."""
    walls = [_fixed_box("w1", 6, 3.25, 0.2, 6.5), _fixed_box("w2", 8.5, 4.75, 0.2, 6.5)]
    return load_scene_string(_DISC_ROBOT.format(
        name="building", start="[2, 2, 0]", goal="[10.5, 6, 0]", workspace="[0, 12, 0, 8]",
        obstacles="\n".join(walls)))


def walled_off_scene() -> Scene:
    """The goal's room closed by four walls."""
    walls = [_fixed_box("n", 9, 5.5, 3.2, 0.2), _fixed_box("s", 9, 2.5, 3.2, 0.2),
             _fixed_box("e", 10.5, 4, 0.2, 3.2), _fixed_box("w", 7.5, 4, 0.2, 3.2)]
    return load_scene_string(_DISC_ROBOT.format(
        name="walled_off", start="[2, 2, 0]", goal="[9, 4, 0]", workspace="[0, 12, 0, 8]",
        obstacles="\n".join(walls)))


#: Name -> builder, for the benchmark's command line.
SCENES = {"pivot": pivot_scene, "pivot_square": lambda: pivot_scene(square=True),
          "building": building_scene, "walled_off": walled_off_scene}
