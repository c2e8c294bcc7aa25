"""JSON Schemas of the scene and result files, shipped with the package.

``scene.schema.json`` and ``result.schema.json`` are generated from the dataclasses of
``mdmp_drake.scene`` and ``mdmp_drake.result`` by ``python -m mdmp_drake.schema`` (never edited by
hand; a test checks that the shipped files match the dataclasses). In the scene schema a tagged
shape such as ``!Disc {radius: 0.2}`` is the one-key object ``{"Disc": {"radius": 0.2}}``.

This module only reads and applies the shipped files (it imports nothing of the package), so
``result`` can use it to name the malformed field of a result file.
"""

import functools
import json
from importlib import resources
from typing import Any

#: The kinds of file that have a schema.
KINDS = ("scene", "result")


def filename(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"no schema {kind!r} (known: {', '.join(KINDS)})")
    return f"{kind}.schema.json"


@functools.cache
def load(kind: str) -> dict[str, Any]:
    """The shipped JSON Schema of ``kind`` ("scene" or "result")."""
    text = resources.files(__name__).joinpath(filename(kind)).read_text(encoding="utf-8")
    return json.loads(text)


def field_path(parts) -> str:
    """A JSON path as the loaders name fields: ``obstacles[3].geometry[0]``."""
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


@functools.cache
def _validator(kind: str):
    import jsonschema

    schema = load(kind)
    cls = jsonschema.validators.validator_for(schema)
    # JSON Schema counts 21.0 as an integer; the loaders do not (an integer field given 21.0
    # is refused, as YAML and Python tell the two apart): only ints are integers here.
    checker = cls.TYPE_CHECKER.redefine(
        "integer", lambda _, value: isinstance(value, int) and not isinstance(value, bool))
    return jsonschema.validators.extend(cls, type_checker=checker)(schema)


def errors(kind: str, data: Any) -> list[str]:
    """Every way ``data`` breaks the schema, each as "field: message", most relevant first."""
    from jsonschema.exceptions import best_match

    found = list(_validator(kind).iter_errors(data))
    if not found:
        return []
    best = best_match(found)  # descends into oneOf/anyOf to the most specific error
    rest = [e for e in found if e is not best and best not in e.context]
    return [f"{field_path(e.absolute_path) or '(top level)'}: {e.message}" for e in [best, *rest]]


def check(kind: str, data: Any) -> None:
    """Raise ValueError naming the first field of ``data`` that breaks the schema of ``kind``."""
    found = errors(kind, data)
    if found:
        more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
        raise ValueError(f"not a valid {kind}: {found[0]}{more}")


__all__ = ["KINDS", "check", "errors", "field_path", "load"]
