"""Loading a scene: read and validate it (``mdmp_drake.scene``), then check its geometry in the
Drake world (``mdmp_drake.world``).

The two steps live in different modules so that the arrows keep pointing one way (scene ->
world -> loader): the schema knows nothing of Drake's geometry, and the world builds on the
schema.
"""

from pathlib import Path

from mdmp_drake.scene import Scene, parse_scene_string, read_scene_text
from mdmp_drake.scene_warnings import warn_scene
from mdmp_drake.world import check_scene_geometry


def load_scene_string(text: str, *, source: str = "<string>", check_geometry: bool = True,
                      warn: bool = True) -> Scene:
    """Load and validate a scene from YAML text.

    Args:
        text: the YAML document.
        source: a name for the text used in error messages (a file path).
        check_geometry: also check the start and goal against fixed geometry and the obstacles
            against the workspace (builds a World).
        warn: issue a ``SceneWarning`` for each suspect part of a valid scene (obstacles
            overlapping at rest, angles outside [-2 pi, 2 pi]; ``mdmp_drake.scene_warnings``).

    Raises:
        SceneError: the text is not a valid scene; the message names the source and field.
    """
    scene = parse_scene_string(text, source=source)
    if check_geometry:
        check_scene_geometry(scene, source=source)
    if warn:
        warn_scene(scene, source=source, stacklevel=2)
    return scene


def load_scene(path: str | Path, *, check_geometry: bool = True, warn: bool = True) -> Scene:
    """Load and validate a scene file (``load_scene_string``). Raises SceneError naming the
    file and field; warns (``SceneWarning``) about suspect parts."""
    return load_scene_string(read_scene_text(path), source=str(path),
                             check_geometry=check_geometry, warn=warn)


__all__ = ["load_scene", "load_scene_string"]
