"""Shared test fixtures: one scene builder for the tests that write small scenes inline, and the
malformed-scene corpus (``tests/data/bad_scenes``) for every front end that must refuse it."""

from pathlib import Path

import pytest

import mdmp_drake.scene as scene_module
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


class BadSceneCorpus:
    """The malformed-scene corpus: ``tests/data/bad_scenes/*.yaml``, each file breaking one thing
    and starting with ``# field: <path>`` (the field the error must name) or ``# field: -`` when no
    field applies; the oversized case, ``huge``, is written on demand instead of committed."""

    DIR = Path(__file__).parent / "data" / "bad_scenes"
    FIELD_PREFIX = b"# field: "
    NO_FIELD = "-"
    HUGE = "huge"
    #: At least this many files: the corpus covers every validation rule of mdmp_drake.scene.
    MIN_FILES = 32

    @classmethod
    def files(cls) -> list[Path]:
        return sorted(cls.DIR.glob("*.yaml"))

    @classmethod
    def expected_field(cls, path: Path) -> str | None:
        """The field named by the file's first line (None for ``# field: -``)."""
        with path.open("rb") as f:
            first = f.readline().rstrip(b"\r\n")
        if not first.startswith(cls.FIELD_PREFIX):
            raise ValueError(f"{path.name}: the first line must be '# field: <path or ->'")
        field = first[len(cls.FIELD_PREFIX):].decode("ascii").strip()
        return None if field == cls.NO_FIELD else field

    @classmethod
    def write_huge(cls, directory: Path) -> Path:
        """Write ``huge.yaml`` (a valid scene padded past MAX_SCENE_BYTES) into ``directory``."""
        path = directory / f"{cls.HUGE}.yaml"
        valid = (cls.DIR / "nan_radius.yaml").read_text().replace("radius: .nan", "radius: 0.25")
        line = "#" * 99 + "\n"
        with path.open("w") as f:
            f.write(f"# field: {cls.NO_FIELD}\n# defect: larger than MAX_SCENE_BYTES\n")
            f.write(valid)
            f.write(line * (scene_module.MAX_SCENE_BYTES // len(line) + 1))
        return path

    @classmethod
    def path(cls, stem: str, directory: Path) -> Path:
        """The corpus file ``stem``; ``huge`` is written into ``directory`` first."""
        return cls.write_huge(directory) if stem == cls.HUGE else cls.DIR / f"{stem}.yaml"


@pytest.fixture(scope="session")
def bad_scenes() -> type[BadSceneCorpus]:
    return BadSceneCorpus


def pytest_generate_tests(metafunc):
    """``bad_scene_path``: one test per corpus file; ``bad_scene_stem``: the same plus ``huge``."""
    if "bad_scene_path" in metafunc.fixturenames:
        files = BadSceneCorpus.files()
        metafunc.parametrize("bad_scene_path", files, ids=[p.stem for p in files])
    if "bad_scene_stem" in metafunc.fixturenames:
        stems = [p.stem for p in BadSceneCorpus.files()] + [BadSceneCorpus.HUGE]
        metafunc.parametrize("bad_scene_stem", stems, ids=stems)
