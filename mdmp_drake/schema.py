"""Generate the JSON Schemas of the scene and result files from their dataclasses.

The schema of each dataclass is read from its type hints (float, int, bool, str, lists, optional
fields, the tagged shape union), its defaults and the comment above each field (the scene's
Drake-style field comments, or a docstring's ``Attributes:`` entry); the allowed values of the
string fields come from the package's own constants. ``python -m mdmp_drake.schema`` writes the
files shipped in ``mdmp_drake/schemas/``; ``--check`` exits 1 when they are out of date.

A scene's JSON form is its YAML read with the shape tags kept as one-key objects
(``!Disc {radius: 0.2}`` -> ``{"Disc": {"radius": 0.2}}``; an untagged shape is a Disc, as the
loader reads it): ``scene_json_form`` gives it.
"""

import argparse
import dataclasses as dc
import inspect
import json
import re
import sys
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union

from mdmp_drake import schemas
from mdmp_drake.result import Result
from mdmp_drake.scene import (
    FIELD_RANGES,
    MAX_COORD,
    MAX_VERTICES,
    OBSTACLE_MODES,
    PLANNER_SOLVERS,
    REFINEMENT_OBJECTIVES,
    ROBOT_MODELS,
    SHAPE_TYPES,
    Box,
    Disc,
    Limits,
    Obstacle,
    Polygon,
    Robot,
    Scene,
    Weights,
    _read_raw,
    json_form,
)
from mdmp_drake.systems import MODEL_INPUTS

DIALECT = "https://json-schema.org/draft/2020-12/schema"
#: String fields with a closed set of values, (class name, field) -> the values.
ENUMS = {
    ("Robot", "model"): ROBOT_MODELS,
    ("Obstacle", "mode"): OBSTACLE_MODES,
    ("Planner", "solver"): PLANNER_SOLVERS,
    ("Refinement", "objective"): REFINEMENT_OBJECTIVES,
    ("ObstacleResult", "mode"): OBSTACLE_MODES,
}

#: List fields of a fixed length, or a (shortest, longest) range, as the loader checks them
#: (``scene.validate_scene``): poses and offsets x, y, theta; a workspace's four bounds; a
#: box's two sides; a polygon's vertices; the weights and limits of each input of the model.
_INPUTS = (min(MODEL_INPUTS.values()), max(MODEL_INPUTS.values()))
LIST_LENGTHS: dict[type, dict[str, int | tuple[int, int]]] = {
    Disc: {"offset": 3},
    Box: {"size": 2, "offset": 3},
    Polygon: {"vertices": (3, MAX_VERTICES), "offset": 3},
    Limits: {"lower": _INPUTS, "upper": _INPUTS},
    Robot: {"geometry": (1, None)},
    Scene: {"start": 3, "goal": 3, "workspace": 4},
    Obstacle: {"pose": 3, "geometry": (1, None)},
    Weights: {"M_u": _INPUTS, "M_x": 3, "M_g": 3},
}
#: Fields a scene must give: those whose default the loader refuses (a radius of 0, an empty
#: geometry or name).
REQUIRED: dict[type, tuple[str, ...]] = {
    Disc: ("radius",), Box: ("size",), Polygon: ("vertices",), Scene: ("robot",),
    Robot: ("geometry",), Obstacle: ("name", "geometry"),
}
#: String fields that must not be empty.
NONEMPTY = {(Scene, "name"), (Obstacle, "name")}

_FIELD_LINE = re.compile(r"^\s+(\w+)\s*:")
_ATTR_LINE = re.compile(r"^ {4}(\w+): (.*)$")


def field_comments(cls: type) -> dict[str, str]:
    """Field -> its description: the ``#`` comment lines just above it in the class body, else
    its entry under ``Attributes:`` in the class docstring."""
    out: dict[str, str] = {}
    doc = inspect.getdoc(cls) or ""
    if "Attributes:" in doc:
        name = None
        for line in doc.split("Attributes:", 1)[1].splitlines():
            m = _ATTR_LINE.match(line)
            if m:
                name = m.group(1)
                out[name] = m.group(2).strip()
            elif name and line.strip():
                out[name] += " " + line.strip()
    comment: list[str] = []
    for line in inspect.getsource(cls).splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            comment.append(stripped.lstrip("#").lstrip(":").strip())
            continue
        m = _FIELD_LINE.match(line)
        if m and comment:
            out[m.group(1)] = " ".join(comment)
        comment = []
    return out


def _json_default(f: dc.Field) -> Any:
    if f.default is not dc.MISSING:
        value = f.default
    elif f.default_factory is not dc.MISSING:
        value = f.default_factory()
    else:
        return dc.MISSING
    if dc.is_dataclass(value):
        return dc.MISSING  # nested objects: their own fields carry the defaults
    if (isinstance(value, float) and value != value) or value in (float("inf"), float("-inf")):
        return dc.MISSING
    return value


class _Builder:
    """Schemas of dataclasses, each once under ``$defs``."""

    def __init__(self, *, nullable_numbers: bool):
        # Result files write non-finite numbers as null (``result.json_safe``).
        self.nullable_numbers = nullable_numbers
        self.defs: dict[str, dict] = {}

    def type_schema(self, tp: object) -> dict[str, Any]:
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if origin in (Union, types.UnionType):
            options = [a for a in args if a is not type(None)]
            if set(options) == set(SHAPE_TYPES):
                # As the loader reads it, an untagged mapping is the first option (a Disc).
                return {"oneOf": [*(self.tagged(a) for a in options), self.ref(options[0])]}
            parts = [self.type_schema(a) for a in options]
            if type(None) in args:
                parts.append({"type": "null"})
            return parts[0] if len(parts) == 1 else {"anyOf": parts}
        if origin is Literal:
            return {"enum": list(args)}
        if dc.is_dataclass(tp):
            return self.ref(tp)
        if origin is list or tp is list:
            return {"type": "array", **({"items": self.type_schema(args[0])} if args else {})}
        if origin is dict or tp is dict:
            values = {"additionalProperties": self.type_schema(args[1])} if args else {}
            return {"type": "object", **values}
        if tp is float:
            return {"type": ["number", "null"]} if self.nullable_numbers else {"type": "number"}
        simple = {int: "integer", bool: "boolean", str: "string"}
        if tp in simple:
            return {"type": simple[tp]}
        raise TypeError(f"no JSON Schema for type {tp!r}")

    def tagged(self, cls: type) -> dict[str, Any]:
        return {"type": "object", "properties": {cls.__name__: self.ref(cls)},
                "required": [cls.__name__], "additionalProperties": False}

    def ref(self, cls: type) -> dict[str, str]:
        name = cls.__name__
        if name not in self.defs:
            self.defs[name] = {}  # placeholder against recursion
            self.defs[name] = self.object_schema(cls)
        return {"$ref": f"#/$defs/{name}"}

    def object_schema(self, cls: type) -> dict[str, Any]:
        hints = typing.get_type_hints(cls)
        notes = field_comments(cls)
        props = {}
        must = REQUIRED.get(cls, ())
        for f in dc.fields(cls):
            prop = _constrained(cls, f.name, self.type_schema(hints[f.name]))
            if (cls.__name__, f.name) in ENUMS:
                prop = {**prop, "enum": list(ENUMS[cls.__name__, f.name])}
            if f.name in notes:
                prop = {"description": notes[f.name], **prop}
            default = _json_default(f)
            if default is not dc.MISSING and f.name not in must:
                prop["default"] = default
            props[f.name] = prop
        doc = (inspect.getdoc(cls) or "").split("\n\n")[0].replace("\n", " ")
        required = [f.name for f in dc.fields(cls)
                    if (f.default is dc.MISSING and f.default_factory is dc.MISSING)
                    or f.name in must]
        return {"type": "object", "description": doc, "properties": props,
                **({"required": required} if required else {}), "additionalProperties": False}


def _bounded(schema: dict[str, Any], bounds: tuple) -> dict[str, Any]:
    """A number schema with the range ``bounds`` (low, high; an infinite high is no bound)."""
    lo, hi = bounds
    out = {**schema, "minimum": lo}
    if hi != float("inf"):
        out["maximum"] = hi
    return out


def _numbers(schema: dict[str, Any], bounds: tuple) -> dict[str, Any]:
    """``schema`` (a number, or an optional number) with the range ``bounds``."""
    if "anyOf" in schema:
        return {"anyOf": [_numbers(s, bounds) if s.get("type") == "number" else s
                          for s in schema["anyOf"]]}
    return _bounded(schema, bounds)


def _length(schema: dict[str, Any], length: int | tuple) -> dict[str, Any]:
    lo, hi = (length, length) if isinstance(length, int) else length
    out = {**schema, "minItems": lo}
    if hi is not None:
        out["maxItems"] = hi
    return out


def _constrained(cls: type, name: str, schema: dict[str, Any]) -> dict[str, Any]:
    """A field's schema with the loader's range (FIELD_RANGES), list length (LIST_LENGTHS) and
    non-empty strings added."""
    bounds = FIELD_RANGES.get(cls, {}).get(name)
    length = LIST_LENGTHS.get(cls, {}).get(name)
    if bounds is not None and schema.get("type") == "array":
        if isinstance(bounds, list):  # one range per entry: x, y, theta
            schema = {**schema, "prefixItems": [_bounded(schema["items"], b) for b in bounds],
                      "items": False}
        else:
            schema = {**schema, "items": _bounded(schema["items"], bounds)}
    elif bounds is not None:
        schema = _numbers(schema, bounds)
    if cls is Polygon and name == "vertices":
        vertex = _length(_bounded_items(schema["items"], (-MAX_COORD, MAX_COORD)), 2)
        schema = {**schema, "items": vertex}
    if length is not None:
        schema = _length(schema, length)
    if (cls, name) in NONEMPTY:
        schema = {**schema, "minLength": 1}
    return schema


def _bounded_items(schema: dict[str, Any], bounds: tuple) -> dict[str, Any]:
    return {**schema, "items": _bounded(schema["items"], bounds)}


def _document(cls: type, kind: str, *, nullable_numbers: bool, title: str) -> dict[str, Any]:
    b = _Builder(nullable_numbers=nullable_numbers)
    b.ref(cls)
    top = b.defs.pop(cls.__name__)
    return {"$schema": DIALECT, "$id": f"mdmp_drake/{schemas.filename(kind)}", "title": title,
            **top, "$defs": dict(sorted(b.defs.items()))}


def _model_is(model: str) -> dict[str, Any]:
    """The condition "the robot model is ``model``" on a Robot (an absent model is the
    default)."""
    cond: dict[str, Any] = {"properties": {"model": {"const": model}}}
    if model != Robot.model:
        cond["required"] = ["model"]
    return cond


def _inputs(n: int) -> dict[str, Any]:
    return {"minItems": n, "maxItems": n}


def _cross_field(defs: dict[str, Any], top: dict[str, Any]) -> None:
    """The loader's checks that tie one field to another and a schema can state: the lengths
    of control limits and M_u follow the robot model's inputs (``systems.MODEL_INPUTS``), and
    rho is given for planar obstacles only."""
    defs["Robot"]["allOf"] = [
        {"if": _model_is(m), "then": {"properties": {"limits": {"anyOf": [
            {"type": "null"},
            {"properties": {"lower": _inputs(n), "upper": _inputs(n)}}]}}}}
        for m, n in MODEL_INPUTS.items()]
    top["allOf"] = [
        {"if": {"properties": {"robot": _model_is(m)}},
         "then": {"properties": {"weights": {"properties": {"M_u": _inputs(n)}}}}}
        for m, n in MODEL_INPUTS.items()]
    defs["Obstacle"]["allOf"] = [
        {"if": {"not": {"properties": {"mode": {"const": "planar"}}, "required": ["mode"]}},
         "then": {"properties": {"rho": {"type": "null"}}}}]


def scene_schema() -> dict[str, Any]:
    """JSON Schema of a scene file (in its JSON form), generated from ``scene.Scene``: types,
    defaults, allowed values, the loader's ranges (``scene.FIELD_RANGES``), list lengths
    (``LIST_LENGTHS``), required fields (``REQUIRED``) and the cross-field checks a schema can
    state (``_cross_field``)."""
    doc = _document(Scene, "scene", nullable_numbers=False, title="mdmp_drake scene")
    top = {k: v for k, v in doc.items() if k != "$defs"}
    _cross_field(doc["$defs"], top)
    return {**top, "$defs": doc["$defs"]}


def result_schema() -> dict[str, Any]:
    """JSON Schema of ``result.json``, generated from ``result.Result``."""
    return _document(Result, "result", nullable_numbers=True, title="mdmp_drake result")


GENERATORS = {"scene": scene_schema, "result": result_schema}


def scene_json_form(text: str, *, source: str = "<string>") -> Any:
    """A scene's YAML text as the data its JSON Schema describes (tags as one-key objects).

    Raises:
        SceneError: the text is not YAML, or is outside the safe subset the loader reads.
    """
    return json_form(_read_raw(text, source))


def schema_text(kind: str) -> str:
    return json.dumps(GENERATORS[kind](), indent=1, ensure_ascii=False) + "\n"


def shipped_path(kind: str) -> Path:
    return Path(schemas.__file__).with_name(schemas.filename(kind))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mdmp_drake.schema", description=__doc__)
    p.add_argument("--check", action="store_true",
                   help="exit 1 when a shipped schema differs from the dataclasses")
    args = p.parse_args(argv)
    stale = []
    for kind in GENERATORS:
        path = shipped_path(kind)
        text = schema_text(kind)
        if args.check:
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                stale.append(str(path))
            continue
        from mdmp_drake.result import write_atomic

        write_atomic(path, text)
        print(f"wrote {path}")
    if stale:
        print(f"out of date: {', '.join(stale)} (run python -m mdmp_drake.schema)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
