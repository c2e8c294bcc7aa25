"""Scenes bundled with the package, as YAML files beside this module.

Each file starts with a comment block saying what it models. ``ias`` (the paper's IAS domain) is
the default scene.

    >>> from mdmp_drake import scenes
    >>> scenes.names()
    ['doorway', 'ias', 'ias_dct_few', 'ias_dct_less', 'ias_lshape_heavy', 'ias_lshape_short',
     'one_obstacle', 'rotate_bar', 'rotation_discs', 'rotation_exact', 'sofa', 'two_side_by_side']
    >>> scene = scenes.load("ias")
"""

from importlib import resources
from pathlib import Path

from mdmp_drake.loader import load_scene
from mdmp_drake.scene import Scene, SceneError

#: Name of the scene used when none is given.
DEFAULT = "ias"

_SUFFIX = ".yaml"


def _root():
    return resources.files(__name__)


def names() -> list[str]:
    """Names of the bundled scenes, sorted."""
    return sorted(entry.name.removesuffix(_SUFFIX) for entry in _root().iterdir()
                  if entry.is_file() and entry.name.endswith(_SUFFIX))


def path(name: str) -> Path:
    """Path of the bundled scene file ``name`` (without the ``.yaml`` suffix).

    Raises:
        SceneError: no bundled scene has that name; the message lists the available names.
    """
    available = names()
    if name not in available:
        raise SceneError(f"no bundled scene {name!r} (available: {', '.join(available)})")
    return Path(str(_root().joinpath(name + _SUFFIX)))


def load(name: str = DEFAULT) -> Scene:
    """Load and validate the bundled scene ``name`` (geometry check included)."""
    return load_scene(path(name))


__all__ = ["DEFAULT", "load", "names", "path"]
