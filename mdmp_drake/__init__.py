"""mdmp_drake: minimum displacement motion planning for movable obstacles, built on Drake.

The small public API:

    from mdmp_drake import load_scene, solve, verify
    scene = load_scene("my_scene.yaml")        # or mdmp_drake.scenes.load("ias")
    result = solve(scene)                      # planning, refinement, polish, verification
    result.save("out/result.json")

``mdmp_drake.solve`` and ``mdmp_drake.verify`` are functions, whatever has been imported before:
the pipeline lives in ``mdmp_drake.pipeline``, and the verifier module is imported here once so
that a later ``import mdmp_drake.verify`` cannot rebind the package attribute to the module (use
``from mdmp_drake.verify import ...`` for its other names).
"""

from mdmp_drake import scenes
from mdmp_drake.loader import load_scene, load_scene_string
from mdmp_drake.result import Result
from mdmp_drake.scene import Scene, SceneError
from mdmp_drake.verify import verify

__all__ = [
    "Result",
    "Scene",
    "SceneError",
    "load_scene",
    "load_scene_string",
    "scenes",
    "solve",
    "verify",
]


def solve(scene, **kwargs):
    """Solve a scene end to end; see ``mdmp_drake.pipeline.solve``."""
    from mdmp_drake.pipeline import solve as _solve

    return _solve(scene, **kwargs)
