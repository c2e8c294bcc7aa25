"""Scenes bundled with the package, as YAML files beside this module.

Each file starts with a comment block saying what it models. ``ias`` (the paper's IAS domain) is
the default scene.

    >>> from mdmp_drake import scenes
    >>> scenes.names()
    ['doorway', 'ias', 'ias_dct_few', 'ias_dct_less', 'ias_lshape_heavy', 'ias_lshape_short',
     'one_obstacle', 'planar_bar', 'rotate_bar', 'rotation_discs', 'rotation_exact', 'sofa',
     'two_side_by_side']
    >>> scene = scenes.load("ias")
    >>> scenes.names("namosim")       # namosim maps converted by ``mdmp import namosim``
    ['namosim/1_robot_2_obstacles', 'namosim/intersections_base', 'namosim/minimal_stilman_2005']
"""

from importlib import resources
from pathlib import Path

from mdmp_drake.loader import load_scene
from mdmp_drake.scene import Scene, SceneError

#: Name of the scene used when none is given.
DEFAULT = "ias"

_SUFFIX = ".yaml"
#: Subfolders of bundled maps converted from other tools: ``load("namosim/NAME")``.
NAMESPACES = ("namosim",)


def _root():
    return resources.files(__name__)


def names(namespace: str | None = None) -> list[str]:
    """Names of the bundled scenes, sorted; with ``namespace`` (a subfolder such as
    ``"namosim"``: maps converted from other tools) the names in it, as ``"namosim/NAME"``."""
    if namespace is not None and namespace not in NAMESPACES:
        raise SceneError(f"no bundled scene folder {namespace!r} (known: "
                         f"{', '.join(NAMESPACES)})")
    root = _root() if namespace is None else _root().joinpath(namespace)
    prefix = "" if namespace is None else f"{namespace}/"
    return sorted(prefix + entry.name.removesuffix(_SUFFIX) for entry in root.iterdir()
                  if entry.is_file() and entry.name.endswith(_SUFFIX))


def path(name: str) -> Path:
    """Path of the bundled scene file ``name`` (without the ``.yaml`` suffix).

    Raises:
        SceneError: no bundled scene has that name; the message lists the available names.
    """
    available = names() + [n for folder in NAMESPACES for n in names(folder)]
    if name not in available:
        raise SceneError(f"no bundled scene {name!r} (available: {', '.join(available)})")
    return Path(str(_root().joinpath(name + _SUFFIX)))


def load(name: str = DEFAULT) -> Scene:
    """Load and validate the bundled scene ``name`` (geometry check included)."""
    return load_scene(path(name))


__all__ = ["DEFAULT", "NAMESPACES", "load", "names", "path"]
