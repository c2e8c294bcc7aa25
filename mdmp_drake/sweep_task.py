"""One task of a sweep: a scene's text, overrides of its fields and a seed, solved end to end.

Drake's programs cannot be pickled, so a task travels as plain data (the scene file's text, the
overrides and the seed) and the process that runs it loads the scene and builds its own programs.
``run_task`` solves one task in this process and returns one row of the results table;
``python -m mdmp_drake.sweep_task`` does the same for a task given as JSON on standard input and
prints the row as JSON (the form in which ``mdmp_drake.sweep`` runs each task under its time and
memory limits).
"""

import copy
import dataclasses as dc
import json
import platform
import sys
import time
import traceback
import typing
from typing import Any

import yaml

from mdmp_drake.loader import load_scene_string
from mdmp_drake.scene import (
    _TAGS,
    Scene,
    SceneError,
    _read_raw,
    _Tagged,
    json_form,
    parse_scene_string,
)

#: Status of a task that did not produce a Result (it raised, or hit a limit).
ERROR = "error"


def field_type(path: str) -> object:
    """Type of the scene field at dotted ``path`` (``weights.M_i``).

    Raises:
        SceneError: no scene field has that path; the message lists the allowed keys.
    """
    tp: object = Scene
    for part in path.split("."):
        if not dc.is_dataclass(tp):
            raise SceneError(f"{path!r} does not name a scene field ({part!r} is past a value)")
        hints = typing.get_type_hints(tp)
        if part not in hints:
            allowed = ", ".join(sorted(hints))
            raise SceneError(f"{path!r} does not name a scene field: no {part!r} in "
                             f"{tp.__name__} (allowed: {allowed})")
        tp = hints[part]
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if typing.get_origin(tp) in (typing.Union, type(int | None)) and len(args) == 1:
            tp = args[0]
    return tp


def _yaml_form(value: Any) -> Any:
    """The inverse of ``json_form``: one-key objects named by a shape tag are tagged again."""
    if isinstance(value, dict):
        if len(value) == 1 and next(iter(value)) in _TAGS:
            (tag, body), = value.items()
            return _Tagged(tag, _yaml_form(body))
        return {k: _yaml_form(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_yaml_form(v) for v in value]
    return value


class _Dumper(yaml.SafeDumper):
    """Writes tagged shapes back with their tags."""


_Dumper.add_representer(_Tagged, lambda d, t: (
    d.represent_mapping(f"!{t.tag}", t.value) if isinstance(t.value, dict)
    else d.represent_scalar(f"!{t.tag}", str(t.value))))


def overridden_text(text: str, overrides: dict[str, Any], *, source: str,
                    raw: Any = None) -> str:
    """A scene's YAML text with each dotted field of ``overrides`` set (values in YAML or JSON
    form); the result is checked by the scene loader, which names any bad field.

    Args:
        text: the scene's YAML text.
        overrides: {dotted path: value}.
        source: the scene's name for errors.
        raw: the text already read as raw YAML data (``scene._read_raw``), to save reading it
            again; it is copied, not changed.

    Raises:
        SceneError: a path names no field, or passes through a value that is not a mapping.
    """
    raw = _read_raw(text, source) if raw is None else copy.deepcopy(raw)
    for path, value in overrides.items():
        field_type(path)
        *parents, last = path.split(".")
        obj = raw
        for i, part in enumerate(parents):
            child = obj.get(part)
            if child is None:
                child = obj[part] = {}
            if not isinstance(child, dict):
                raise SceneError(f"{'.'.join(parents[:i + 1])} is not a mapping in the scene",
                                 source=source, field=path)
            obj = child
        obj[last] = _yaml_form(value)
    return yaml.dump(raw, Dumper=_Dumper, sort_keys=False, allow_unicode=True)


def apply_overrides(scene: Scene, overrides: dict[str, Any], *, source: str,
                    check_geometry: bool = True) -> Scene:
    """A copy of ``scene`` with each dotted field of ``overrides`` set, validated as a whole.

    Args:
        scene: the scene.
        overrides: {dotted path: value}; a shape is a tagged YAML value or its JSON form
            ``{"Box": {"size": [0.4, 0.2]}}``.
        source: the scene's name for errors.
        check_geometry: run the loader's geometric checks too (start and goal clear).

    Raises:
        SceneError: a path names no field, or the changed scene is not valid (the message names
            the field).
    """
    if not overrides:
        return scene
    text = overridden_text(scene.to_yaml(), overrides, source=source)
    where = f"{source} with {json.dumps(json_form(overrides), default=str)}"
    if not check_geometry:
        return parse_scene_string(text, source=where)
    return load_scene_string(text, source=where)


def versions() -> dict[str, str]:
    """Versions of mdmp_drake, Drake and Python, for the results table."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python_version": platform.python_version()}
    for column, package in (("mdmp_version", "mdmp_drake"), ("drake_version", "drake")):
        try:
            out[column] = version(package)
        except PackageNotFoundError:
            out[column] = "unknown"
    return out


def base_row(task: dict[str, Any]) -> dict[str, Any]:
    """The columns every row has, filled from the task (the outcome columns empty)."""
    row = {"task_id": task["id"], "scene": task["scene"], "seed": int(task["seed"]),
           "status": ERROR, "feasible": False, "sum_y": float("nan"), "sum_d": float("nan"),
           "moved": -1, "touched": -1, "planning_s": float("nan"), "refinement_s": float("nan"),
           "polish_s": float("nan"), "joint_s": float("nan"), "verify_s": float("nan"),
           "solve_s": float("nan"), "wall_s": float("nan"), "cpu_s": float("nan"),
           "peak_rss_mb": float("nan"),
           "message": "", "error": "", "host": platform.node()}
    for key, value in task.get("overrides", {}).items():
        row[f"param.{key}"] = json.dumps(value) if isinstance(value, list | dict) else value
    row.update(versions())
    return row


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Solve one task in this process; never raises for a bad task (the row records the error).

    Args:
        task: {"id", "scene" (a label), "scene_text" (YAML), "overrides" ({dotted path: value}),
            "seed"}.
    """
    from mdmp_drake.pipeline import solve

    t0 = time.perf_counter()
    row = base_row(task)
    try:
        scene = load_scene_string(task["scene_text"], source=task["scene"])
        scene = apply_overrides(scene, task.get("overrides", {}), source=task["scene"])
        result = solve(scene, seed=int(task["seed"]))
    except Exception as e:
        row["error"] = f"{type(e).__name__}: {e}"
        row["wall_s"] = time.perf_counter() - t0
        return row
    t = result.timings
    row.update(status=result.status, feasible=bool(result.feasible), sum_y=result.sum_y,
               sum_d=result.sum_d, moved=result.moved, touched=result.touched,
               planning_s=t.planning_s, refinement_s=t.refinement_s, polish_s=t.polish_s,
               joint_s=t.joint_s, verify_s=t.verify_s, solve_s=t.total_s,
               message=result.message, wall_s=time.perf_counter() - t0)
    return row


def main() -> int:
    """Read a task as JSON on stdin, print its row as JSON on the last line of stdout."""
    try:
        task = json.loads(sys.stdin.read())
        row = run_task(task)
        # CPU time of this process, all threads, the imports included.
        row["cpu_s"] = time.process_time()
    except Exception:
        print(traceback.format_exc(), file=sys.stderr)
        return 1
    print(json.dumps(row, allow_nan=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
