"""mdmp_drake: minimum displacement motion planning for movable obstacles, built on Drake.

The small public API:

    from mdmp_drake import load_scene, solve, verify
    scene = load_scene("my_scene.yaml")        # or mdmp_drake.scenes.load("ias")
    result = solve(scene)                      # planning, refinement, polish, verification
    result.save("out/result.json")
"""

from mdmp_drake.loader import load_scene, load_scene_string
from mdmp_drake.result import Result
from mdmp_drake.scene import Scene, SceneError

__all__ = [
    "Result",
    "Scene",
    "SceneError",
    "load_scene",
    "load_scene_string",
    "solve",
    "verify",
]


def solve(scene, **kwargs):
    """Solve a scene end to end; see ``mdmp_drake.solve.solve``."""
    from mdmp_drake.solve import solve as _solve

    return _solve(scene, **kwargs)


def verify(scene, trajectory, displacements, **kwargs):
    """Check Definition 1; see ``mdmp_drake.verify.verify``."""
    from mdmp_drake.verify import verify as _verify

    return _verify(scene, trajectory, displacements, **kwargs)
